// Process-wide memory settings of the tools that build arrays of hundreds of megabytes (ldimesh,
// lccvd). On this project's machines (virtual machines, the GPU hosts among them) a first touch
// of a 4 KiB page costs several microseconds (measured on the 2-core VM: 400 MB in 1.1 s), so
// page faults were a visible share of these tools' runs. Neither setting changes any result.
#pragma once

namespace hpv {

// Freed blocks stay in the heap for the next allocation instead of going back to the kernel
// (glibc serves blocks above 128 KiB-32 MiB with mmap and unmaps them on free, so every pass
// that builds and drops a large table faulted its pages in afresh). Costs peak RSS.
void keep_freed_memory();

// Re-executes the process once (execv of /proc/self/exe, same arguments) with glibc's malloc
// backing its memory by transparent huge pages (GLIBC_TUNABLES=glibc.malloc.hugetlb=1, read
// only at startup): 2 MiB pages, 512 times fewer faults. Returns without re-executing when the
// tunable is already set, when HPV_HUGE_PAGES=0 (a same-run baseline), when the kernel does not
// give huge pages on request only (transparent_hugepage "madvise" mode, as on these VMs), or when
// the exec fails (the run then goes on with ordinary pages).
void use_huge_page_malloc(char** argv);

}  // namespace hpv
