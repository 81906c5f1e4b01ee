/*
 * xstate_shim.c - LD_PRELOAD library for Debian bookworm's user-mode Linux 6.1
 * (/usr/bin/linux.uml) on hosts whose XSAVE image is larger than UML's buffer.
 *
 * Built and preloaded by scripts/with-vcan (FWID_VCAN_XSTATE_FIX=auto|on|off);
 * never committed as a binary.
 *
 * The problem.  UML keeps each guest thread's FPU state in a buffer of its own
 * and moves it in and out of the host process that runs the guest code with
 * PTRACE_GETREGSET / PTRACE_SETREGSET NT_X86_XSTATE on every guest system
 * call, context switch and page fault.  That buffer is smaller than the
 * host's XSAVE image on CPUs with AVX-512/AMX: linux.uml 6.1.176 uses 2696
 * bytes (x87, SSE, AVX, AVX-512: everything but the dynamically enabled AMX
 * state), older builds sizeof(struct _xstate) = 832 (legacy FXSAVE area
 * 0-511, XSAVE header 512-575, AVX YMM_Hi128 576-831).  The host answers a
 * short GETREGSET with the first bytes of its standard-format image, but
 * refuses (EFAULT) a SETREGSET shorter than the whole image (11008 bytes on
 * an AVX-512 + AMX Xeon: CPUID leaf 0xD subleaf 0 EBX; dmesg's "context size
 * is 10688 bytes" is the kernel's compacted size).  The first
 * put_fp_registers() then fails and UML kills init ("Attempted to kill init!
 * exitcode=0x0000000b").  Newer UML sizes the buffer from the host's
 * regset; bookworm has no newer UML.
 *
 * The fix.  Only PTRACE_SETREGSET NT_X86_XSTATE is changed (when the host's
 * image is smaller than UML's buffer, on a CPU without AVX, the host takes the
 * long buffer as it is and the request is passed through):
 *   1. GETREGSET the tracee's whole current image into a scratch buffer,
 *   2. copy UML's bytes over it: the legacy area, and every state component
 *      that lies wholly inside UML's buffer (offsets and sizes from CPUID 0xD),
 *   3. XSTATE_BV: UML's bits for those components, the tracee's current bits
 *      for the others (their data is the tracee's own); XCOMP_BV and the
 *      reserved header bytes stay as the host wrote them, zero, as SETREGSET
 *      demands,
 *   4. SETREGSET the whole image.
 * GETREGSET is passed through: the host already copies the first bytes of the
 * same image into UML's short buffer, which is exactly UML's view.  Every
 * other ptrace() request goes to libc's ptrace() unchanged.
 *
 * Why UML's copy must win for every component it holds: UML lets the stub's
 * SIGSEGV handler run in the tracee on each guest page fault; the host resets
 * the FPU state for the handler and UML restores its own copy afterwards.
 * Copying only the first 832 bytes (and keeping the tracee's AVX-512 state)
 * lost the AVX-512 registers at every page fault: kmod's EVEX string functions
 * then went wrong and `modprobe can` failed with EINVAL.
 *
 * What that costs the guest: the state past UML's buffer (AMX here; AVX-512
 * too with an 832-byte buffer) is not kept per guest thread: it stays in the
 * host process, which UML shares between the threads of one guest process,
 * and is reset at every guest page fault.  scripts/with-vcan therefore turns
 * AVX-512 off in the guest's glibc, numpy and OpenBLAS whenever it preloads
 * this library (see guest_cpu_env there).  AMX cannot be used in the guest at
 * all: it needs arch_prctl(ARCH_REQ_XCOMP_PERM), which UML's kernel does not
 * implement.
 *
 * Optional reporting: if FWID_VCAN_SHIM_REPORT names a file at load time, one
 * line is appended to it at load and one at the first rewritten SETREGSET
 * (scripts/with-vcan --check shows them).  scripts/with-vcan sets LD_PRELOAD
 * on linux.uml's own exec only (after pinning its CPU), so no wrapper such as
 * taskset or env sits between: the library leaves the environment alone.
 *
 * Care taken because this code runs inside UML's kernel:
 *   * no large stack buffers (UML kernel stacks are 16 KiB): scratch buffers
 *     come from a small static pool, claimed atomically, allocated with mmap
 *     at load (an mmap per call beyond the pool, which does not happen in
 *     practice: UML issues ptrace from one thread);
 *   * no malloc and no FILE stdio after load; errno is preserved on success.
 */
#define _GNU_SOURCE
#include <cpuid.h>
#include <dlfcn.h>
#include <elf.h>
#include <errno.h>
#include <fcntl.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/ptrace.h>
#include <sys/uio.h>
#include <unistd.h>

#ifndef NT_X86_XSTATE
#define NT_X86_XSTATE 0x202
#endif

#define XSAVE_HDR_OFFSET 512      /* the XSAVE header follows the 512-byte legacy area */
#define XSAVE_EXT_OFFSET 576      /* extended components start after the 64-byte header */
#define XSAVE_MIN_VIEW 832        /* sizeof(struct _xstate): legacy + header + YMM_Hi128 */
#define POOL_SLOTS 4

typedef long (*ptrace_fn)(enum __ptrace_request, ...);

static ptrace_fn real_ptrace;
static size_t scratch_size;                /* page-rounded, >= any host image */
static void *pool[POOL_SLOTS];
static int pool_busy[POOL_SLOTS];
static char report_path[512];
/* standard-format layout of the user state components, from CPUID 0xD */
static uint64_t xfeatures_user;            /* XCR0 as CPUID 0xD.0 EDX:EAX reports it */
static uint32_t comp_offset[64], comp_size[64];
static int widened_reported;
static int passed_reported;

static void report(const char *line)
{
    if (!report_path[0])
        return;
    int fd = open(report_path, O_WRONLY | O_APPEND | O_CREAT | O_CLOEXEC, 0600);
    if (fd < 0)
        return;
    ssize_t ignored = write(fd, line, strlen(line));
    (void)ignored;
    close(fd);
}

__attribute__((constructor)) static void shim_init(void)
{
    unsigned eax = 0, ebx = 0, ecx = 0, edx = 0;
    const char *path = getenv("FWID_VCAN_SHIM_REPORT");
    char line[256];

    real_ptrace = (ptrace_fn)dlsym(RTLD_NEXT, "ptrace");
    if (path && strlen(path) < sizeof(report_path))
        strcpy(report_path, path);

    /* EBX: size of the standard-format image for the features enabled in
     * XCR0 (what the host's regset is); ECX: for every supported feature. */
    if (__get_cpuid_max(0, NULL) >= 0xD)
        __cpuid_count(0xD, 0, eax, ebx, ecx, edx);
    size_t want = ebx > ecx ? ebx : ecx;
    if (want < XSAVE_MIN_VIEW)
        want = XSAVE_MIN_VIEW;
    xfeatures_user = ((uint64_t)edx << 32) | eax;
    for (int i = 2; i < 64; i++) {
        unsigned a = 0, b = 0, c = 0, d = 0;
        if (!(xfeatures_user & (1ULL << i)))
            continue;
        __cpuid_count(0xD, i, a, b, c, d);
        comp_size[i] = a;                   /* EAX: size; EBX: standard-format offset */
        comp_offset[i] = b;
    }
    want += 4096;                           /* room to detect a larger regset */
    scratch_size = (want + 4095) & ~(size_t)4095;
    for (int i = 0; i < POOL_SLOTS; i++) {
        void *p = mmap(NULL, scratch_size, PROT_READ | PROT_WRITE,
                       MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
        pool[i] = p == MAP_FAILED ? NULL : p;
    }
    snprintf(line, sizeof line,
             "xstate shim loaded: CPUID 0xD EBX %u ECX %u, scratch %zu B\n",
             ebx, ecx, scratch_size);
    report(line);
}

/* The components that lie wholly inside UML's n-byte buffer (x87 and SSE are
 * in the legacy area), and where the last of them ends. */
static uint64_t uml_components(size_t n, size_t *end)
{
    uint64_t mask = 0x3;
    *end = XSAVE_EXT_OFFSET;
    for (int i = 2; i < 64; i++) {
        size_t stop = (size_t)comp_offset[i] + comp_size[i];
        if (comp_size[i] && comp_offset[i] >= XSAVE_EXT_OFFSET && stop <= n) {
            mask |= 1ULL << i;
            if (stop > *end)
                *end = stop;
        }
    }
    return mask;
}

static void *scratch_get(int *slot)
{
    for (int i = 0; i < POOL_SLOTS; i++) {
        if (pool[i] && !__atomic_exchange_n(&pool_busy[i], 1, __ATOMIC_ACQUIRE)) {
            *slot = i;
            return pool[i];
        }
    }
    *slot = -1;
    void *p = mmap(NULL, scratch_size, PROT_READ | PROT_WRITE,
                   MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    return p == MAP_FAILED ? NULL : p;
}

static void scratch_put(void *p, int slot)
{
    if (slot >= 0)
        __atomic_store_n(&pool_busy[slot], 0, __ATOMIC_RELEASE);
    else if (p)
        munmap(p, scratch_size);
}

/* SETREGSET NT_X86_XSTATE from a buffer smaller than the host's image. */
static long set_xstate_widened(pid_t pid, struct iovec *uml)
{
    int slot, saved_errno = errno;
    long rc;
    unsigned char *full = scratch_get(&slot);

    if (!full || uml->iov_len < XSAVE_EXT_OFFSET)
        return real_ptrace(PTRACE_SETREGSET, pid, (void *)NT_X86_XSTATE, uml);
    struct iovec cur = { full, scratch_size };
    rc = real_ptrace(PTRACE_GETREGSET, pid, (void *)NT_X86_XSTATE, &cur);
    if (rc < 0 || cur.iov_len >= scratch_size || cur.iov_len < uml->iov_len) {
        /* cannot read the image, or it is smaller than UML's buffer (a host
         * without AVX, or a UML that sizes its buffer from the host's CPUID:
         * the host takes the long buffer as it is) */
        if (rc == 0 && cur.iov_len < uml->iov_len && !passed_reported) {
            char line[256];
            passed_reported = 1;
            snprintf(line, sizeof line,
                     "xstate shim: SETREGSET of %zu B passed through: not smaller than"
                     " the host's %zu B image\n", uml->iov_len, cur.iov_len);
            report(line);
        }
        scratch_put(full, slot);
        errno = saved_errno;
        return real_ptrace(PTRACE_SETREGSET, pid, (void *)NT_X86_XSTATE, uml);
    }
    size_t n = uml->iov_len, end;
    uint64_t uml_bv, cur_bv, keep = uml_components(n, &end);
    memcpy(&cur_bv, full + XSAVE_HDR_OFFSET, sizeof cur_bv);
    memcpy(&uml_bv, (unsigned char *)uml->iov_base + XSAVE_HDR_OFFSET, sizeof uml_bv);
    uint64_t bv = (uml_bv & keep) | (cur_bv & ~keep);
    memcpy(full, uml->iov_base, XSAVE_HDR_OFFSET);              /* legacy area */
    memcpy(full + XSAVE_HDR_OFFSET, &bv, sizeof bv);             /* XSTATE_BV */
    if (end > XSAVE_EXT_OFFSET)                                  /* components 2.. */
        memcpy(full + XSAVE_EXT_OFFSET,
               (unsigned char *)uml->iov_base + XSAVE_EXT_OFFSET, end - XSAVE_EXT_OFFSET);
    struct iovec whole = { full, cur.iov_len };
    rc = real_ptrace(PTRACE_SETREGSET, pid, (void *)NT_X86_XSTATE, &whole);
    int set_errno = errno;
    if (rc == 0 && !widened_reported) {
        char line[256];
        widened_reported = 1;
        snprintf(line, sizeof line,
                 "xstate shim: SETREGSET of %zu B written as the whole %zu B image;"
                 " components kept per guest thread %#llx, left to the host process %#llx\n",
                 uml->iov_len, cur.iov_len, (unsigned long long)keep,
                 (unsigned long long)(xfeatures_user & ~keep));
        report(line);
    }
    scratch_put(full, slot);
    errno = rc == 0 ? saved_errno : set_errno;
    return rc;
}

long ptrace(enum __ptrace_request request, ...)
{
    va_list ap;
    va_start(ap, request);
    pid_t pid = va_arg(ap, pid_t);
    void *addr = va_arg(ap, void *);
    void *data = va_arg(ap, void *);
    va_end(ap);

    if (!real_ptrace) {
        errno = ENOSYS;
        return -1;
    }
    if (request == PTRACE_SETREGSET && (uintptr_t)addr == NT_X86_XSTATE && data)
        return set_xstate_widened(pid, data);
    return real_ptrace(request, pid, addr, data);
}
