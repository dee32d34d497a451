/* The few pieces of a C runtime that the win64 binaries need, so that they
 * link against Windows' Universal CRT (the api-ms-win-crt-* DLLs, part of
 * Windows 10 and later) without mingw-w64's static runtime.
 *
 * Why: zig cc builds mingw-w64's runtime from source the first time it links
 * for x86_64-windows-gnu, in one thread: 60-90 s of a fresh machine's first
 * native build, for code no FMU needs. Without it the FMUs' maths (exp, log,
 * sin, cos, pow, tanh, ...) come from the Universal CRT, as CPython's on
 * Windows do, instead of mingw's own static copies.
 *
 * What mingw's runtime would have added and the binaries use:
 * - an entry point: DllMainCRTStartup for the FMUs and the kernel (nothing to
 *   initialise: no constructors, no thread-local data, no atexit), or
 *   mainCRTStartup for a host program (compiled with -DCOSIM_WIN64_EXE: the
 *   Universal CRT's own argument parsing, then exit(main(argc, argv)));
 * - the printf and scanf families, which the Universal CRT exports only as
 *   its __stdio_common_* functions (its headers make the rest inline for
 *   MSVC);
 * - ___chkstk_ms, the stack probe the compiler calls for a frame larger
 *   than a page (it touches each page in turn so that the stack's guard
 *   page is met in order).
 *
 * Built only by zig cc for x86_64-windows-gnu with -nostdlib
 * (cosim.setup.native_fmus); MSVC and mingw builds of the sources use their
 * own runtime and never see this file. */
#define _UCRT
#include <windows.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

/* the Universal CRT's printf option bits. Correct rounding of the exact
 * binary value (_CRT_INTERNAL_PRINTF_STANDARD_ROUNDING, 0x20): without it the
 * CRT of Windows 10 2004 and later rounds a decimal tie away from zero
 * ("%.0f" of 2.5 gives 3, "%.2f" of 0.125 gives 0.13), and pyfloat.h's
 * shortest round-trip digits rest on correct rounding. snprintf and
 * vsnprintf also return the length they would have written
 * (_CRT_INTERNAL_PRINTF_STANDARD_SNPRINTF_BEHAVIOR, 0x2), as C99 says. */
#define C99_PRINTF 0x20
#define C99_SNPRINTF (0x20 | 0x2)

#ifdef COSIM_WIN64_EXE
#include <corecrt_startup.h>

int main(int argc, char **argv);

/* the compiler calls __main first thing in main on this target, where mingw
 * would run its constructors: C has none */
void __main(void);
void __main(void)
{
}

void mainCRTStartup(void);

void mainCRTStartup(void)
{
    _configure_narrow_argv(_crt_argv_unexpanded_arguments);
    _initialize_narrow_environment();
    _set_app_type(_crt_console_app);
    exit(main(*__p___argc(), *__p___argv()));
}
#else
BOOL WINAPI DllMainCRTStartup(HINSTANCE instance, DWORD reason, LPVOID reserved)
{
    (void)instance; (void)reason; (void)reserved;
    return TRUE;
}
#endif

int vsnprintf(char *out, size_t n, const char *format, va_list args)
{
    return __stdio_common_vsprintf(C99_SNPRINTF, out, n, format, NULL, args);
}

/* the body of a variadic wrapper: ``call`` with the arguments after ``format`` as ``args`` */
#define FORWARD(call)                                                                   \
    do {                                                                                \
        va_list args;                                                                   \
        int done;                                                                       \
        va_start(args, format);                                                         \
        done = (call);                                                                  \
        va_end(args);                                                                   \
        return done;                                                                    \
    } while (0)

int snprintf(char *out, size_t n, const char *format, ...)
{
    FORWARD(vsnprintf(out, n, format, args));
}

int sprintf(char *out, const char *format, ...)
{
    FORWARD(__stdio_common_vsprintf(C99_PRINTF, out, (size_t)-1, format, NULL, args));
}

int vfprintf(FILE *stream, const char *format, va_list args)
{
    return __stdio_common_vfprintf(C99_PRINTF, stream, format, NULL, args);
}

int fprintf(FILE *stream, const char *format, ...)
{
    FORWARD(vfprintf(stream, format, args));
}

int printf(const char *format, ...)
{
    FORWARD(vfprintf(stdout, format, args));
}

int sscanf(const char *in, const char *format, ...)
{
    FORWARD(__stdio_common_vsscanf(0, in, (size_t)-1, format, NULL, args));
}

/* ___chkstk_ms: rax holds the size of the frame about to be made; touch one
 * word in every page between the caller's stack pointer and that far below
 * it, top down, and change no register but the flags (rcx and rax are saved). */
__asm__(
    ".text\n"
    ".globl ___chkstk_ms\n"
    "___chkstk_ms:\n"
    "    pushq %rcx\n"
    "    pushq %rax\n"
    "    leaq 24(%rsp), %rcx\n"      /* the caller's stack pointer */
    "1:  cmpq $0x1000, %rax\n"
    "    jb 2f\n"
    "    subq $0x1000, %rcx\n"
    "    orq $0, (%rcx)\n"
    "    subq $0x1000, %rax\n"
    "    jmp 1b\n"
    "2:  subq %rax, %rcx\n"
    "    orq $0, (%rcx)\n"
    "    popq %rax\n"
    "    popq %rcx\n"
    "    ret\n");
