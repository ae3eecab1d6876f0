#!/bin/bash
# Son of Grid Engine job template of Makefile.jobs; scripts/jobs/submit fills in the @FIELDS@ and
# appends one `case` arm per task. Every step is an array job (-t 1-N, N >= 1), so one template
# serves the shards, the merge and the single-task steps alike.
#$ -N @NAME@
#$ -t 1-@TASKS@
# bash, not the queue's default shell: the task arms are bash.
#$ -S /bin/bash
# One log per task, stdout and stderr together: the tools' "error:" lines land next to the task's command.
#$ -o @LOGDIR@/@STEP@.$TASK_ID.log
#$ -j y
TASK=$SGE_TASK_ID
