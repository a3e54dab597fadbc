/* Start-up for running a generated step on an emulated Cortex-M7 (hand-written; copied by
 * the generator): QEMU's MPS2-AN500 board, output through semihosting (newlib's rdimon).
 *
 * The vector table holds the initial stack pointer and the reset handler; the reset handler
 * turns the FPU on (the step is compiled for the hard-float ABI), copies .data from flash,
 * zeroes .bss, sets up
 * semihosting's standard streams and calls main(); exit() ends the emulation with main's
 * status (semihosting SYS_EXIT). Built with -DCAM_MCU_CHECK it starts cam_check.c instead,
 * on cam_mcu_in.bin and cam_mcu_out.bin in QEMU's working folder, and adds what its
 * instruction count and stack measure use (SysTick's wrap handler, the painted stack);
 * with -DCAM_MCU_IMAGE,
 * cam_image.c (the step alone, for the whole-image size).
 */
#include <stdlib.h>

#ifdef CAM_MCU_CHECK /* cam_check.c: its two files, opened on the host through semihosting */
extern int main(int argc, char **argv);
static char cam_mcu_arg0[] = "cam_check", cam_mcu_arg1[] = "cam_mcu_in.bin",
            cam_mcu_arg2[] = "cam_mcu_out.bin";
static char *cam_mcu_argv[] = {cam_mcu_arg0, cam_mcu_arg1, cam_mcu_arg2, 0};
#define CAM_MCU_MAIN() main(3, cam_mcu_argv)
#else
extern int main(void);
#define CAM_MCU_MAIN() main()
#endif
extern void initialise_monitor_handles(void);
extern unsigned long __data_start__, __data_end__, __data_load__, __bss_start__, __bss_end__,
    __stack_top;

void cam_mcu_reset(void);
void cam_mcu_fault(void);

/* The stack's high-water mark: the reset handler paints CAM_MCU_STACK_PAINT bytes below
   its own frame; the deepest word no longer holding the pattern is the deepest use. */
#define CAM_MCU_STACK_PAINT 65536UL
#define CAM_MCU_PATTERN 0xCA5A5A5CUL

void cam_mcu_reset(void) {
  unsigned long *p;
  const unsigned long *src = &__data_load__;
  /* CPACR: full access to CP10 and CP11 (the FPU). */
  *(volatile unsigned long *)0xE000ED88UL |= 0xFUL << 20;
  __asm volatile("dsb\n\tisb" ::: "memory");
  /* .data from its load address in flash (on QEMU as on a part: the ELF loads it there). */
  for (p = &__data_start__; p < &__data_end__; ++p) *p = *src++;
  for (p = &__bss_start__; p < &__bss_end__; ++p) *p = 0;
#ifdef CAM_MCU_CHECK
  { /* paint the stack below this frame (the frame itself is a few words at the top) */
    volatile unsigned long *q = &__stack_top - CAM_MCU_STACK_PAINT / sizeof(unsigned long);
    unsigned long *sp;
    __asm volatile("mov %0, sp" : "=r"(sp));
    while ((unsigned long *)q < sp - 16) *q++ = CAM_MCU_PATTERN;
  }
#endif
  initialise_monitor_handles();
  exit(CAM_MCU_MAIN());
}

void cam_mcu_fault(void) { exit(99); }

#ifdef CAM_MCU_CHECK
/* SysTick's wraps, for cam_check.c's instruction count. */
volatile unsigned long cam_mcu_systick_wraps;
void cam_mcu_systick(void);
void cam_mcu_systick(void) { ++cam_mcu_systick_wraps; }

/* The stack's high-water mark [B]. */
unsigned long cam_mcu_stack_max(void);
unsigned long cam_mcu_stack_max(void) {
  unsigned long *top = &__stack_top, *p = top - CAM_MCU_STACK_PAINT / sizeof(unsigned long);
  while (p < top && *p == CAM_MCU_PATTERN) ++p;
  return (unsigned long)(top - p) * sizeof(unsigned long);
}
#define CAM_MCU_SYSTICK cam_mcu_systick
#else
#define CAM_MCU_SYSTICK cam_mcu_fault
#endif

/* newlib's init/fini arrays call these; without the C run-time start files they are ours. */
void _init(void);
void _fini(void);
void _init(void) {}
void _fini(void) {}

/* The vector table: the initial stack pointer, then the reset and exception handlers. */
struct cam_mcu_vector_table {
  unsigned long *stack;
  void (*handler[15])(void);
};
__attribute__((section(".vectors"), used)) static const struct cam_mcu_vector_table
    cam_mcu_vectors = {&__stack_top,
                       {cam_mcu_reset, cam_mcu_fault, cam_mcu_fault, cam_mcu_fault,
                        cam_mcu_fault, cam_mcu_fault, 0, 0, 0, 0, cam_mcu_fault,
                        cam_mcu_fault, 0, cam_mcu_fault, CAM_MCU_SYSTICK}};
