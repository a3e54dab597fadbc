/* Start-up for running a generated step on an emulated Cortex-M7 (hand-written; copied by
 * the generator): QEMU's MPS2-AN500 board, output through semihosting (newlib's rdimon).
 *
 * The vector table holds the initial stack pointer and the reset handler; the reset handler
 * turns the FPU on (the step is compiled for the hard-float ABI), zeroes .bss, sets up
 * semihosting's standard streams and calls main(); exit() ends the emulation with main's
 * status (semihosting SYS_EXIT). Built with -DCAM_MCU_CHECK it starts cam_check.c instead,
 * on cam_mcu_in.bin and cam_mcu_out.bin in QEMU's working folder.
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
extern unsigned long __bss_start__, __bss_end__, __stack_top;

void cam_mcu_reset(void);
void cam_mcu_fault(void);

void cam_mcu_reset(void) {
  unsigned long *p;
  /* CPACR: full access to CP10 and CP11 (the FPU). */
  *(volatile unsigned long *)0xE000ED88UL |= 0xFUL << 20;
  __asm volatile("dsb\n\tisb" ::: "memory");
  for (p = &__bss_start__; p < &__bss_end__; ++p) *p = 0;
  initialise_monitor_handles();
  exit(CAM_MCU_MAIN());
}

void cam_mcu_fault(void) { exit(99); }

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
                        cam_mcu_fault, 0, cam_mcu_fault, cam_mcu_fault}};
