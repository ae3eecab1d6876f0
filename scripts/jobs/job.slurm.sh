#!/bin/bash
# Slurm job template of Makefile.jobs; scripts/jobs/submit fills in the @FIELDS@ and appends one
# `case` arm per task. Every step is an array job (--array=1-N, N >= 1), so one template serves
# the shards, the merge and the single-task steps alike.
#SBATCH --job-name=@NAME@
#SBATCH --array=1-@TASKS@
#SBATCH --cpus-per-task=@CPUS@
# One log per task (%a: the array index), stdout and stderr together.
#SBATCH --output=@LOGDIR@/@STEP@.%a.log
TASK=$SLURM_ARRAY_TASK_ID
