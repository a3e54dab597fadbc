/* Verification driver (hand-written; copied by the generator): reads input sets as raw
 * doubles from the file IN (CAM_N_IN_TOTAL per set, column-major, in input order), runs the
 * step on each in turn with one workspace (as a control loop would: the solver's warm start
 * carries over), in its generated precision, and writes the outputs as raw doubles to the
 * file OUT. casadi-am's `check` compares them with the symbolic model.
 * Usage: ./cam_check IN OUT
 *
 * On the emulated Cortex-M7 (-DCAM_MCU_CHECK, QEMU run with -icount shift=0: one virtual
 * nanosecond per instruction) it also counts the instructions of each step with SysTick,
 * calibrated on a loop of known length, and prints the largest count
 * (step_instructions_max) and the stack's high-water mark (stack_bytes_max, from the
 * pattern the start-up painted).
 */
#include <stdio.h>

#include "cam_io.h"
#include "cam_step.h"

#ifdef CAM_MCU_CHECK
#define CAM_SYST_CSR (*(volatile unsigned long *)0xE000E010UL)
#define CAM_SYST_RVR (*(volatile unsigned long *)0xE000E014UL)
#define CAM_SYST_CVR (*(volatile unsigned long *)0xE000E018UL)
#define CAM_SYST_MAX 0xFFFFFFUL
extern volatile unsigned long cam_mcu_systick_wraps;
extern unsigned long cam_mcu_stack_max(void);

/* SysTick ticks since it was started: its wraps (counted by the start-up's handler as the
   counter reaches 0) and its down-counter (0 when started, then MAX, ..., 1, 0 again),
   read until the two agree. */
static unsigned long long cam_ticks(void) {
  unsigned long w, v;
  do {
    w = cam_mcu_systick_wraps;
    v = CAM_SYST_CVR;
  } while (w != cam_mcu_systick_wraps);
  return (unsigned long long)w * (CAM_SYST_MAX + 1) + ((CAM_SYST_MAX - v + 1) & CAM_SYST_MAX);
}

/* Ticks of a loop of 2 * 1000000 instructions (subs, bne): the instructions per tick. */
static double cam_instructions_per_tick(void) {
  unsigned long long t0 = cam_ticks(), t1;
  unsigned long n = 1000000UL;
  __asm volatile("1: subs %0, %0, #1\n\tbne 1b" : "+r"(n) : : "cc");
  t1 = cam_ticks();
  return 2e6 / (double)(t1 - t0);
}
#endif

int main(int argc, char **argv) {
  static cam_workspace ws;
  static casadi_real in_buf[CAM_N_IN_TOTAL], out_buf[CAM_N_OUT_TOTAL];
  static double in_d[CAM_N_IN_TOTAL], out_d[CAM_N_OUT_TOTAL];
  const casadi_real *in[CAM_N_IN];
  casadi_real *out[CAM_N_OUT];
  FILE *fin, *fout;
  int i, status, rc = 0;
#ifdef CAM_MCU_CHECK
  unsigned long long t0, worst = 0;
  double ipt = 0.0;
#endif
  if (argc != 3) {
    fprintf(stderr, "usage: %s IN OUT\n", argv[0]);
    return 2;
  }
  for (i = 0; i < CAM_N_IN; ++i) in[i] = in_buf + cam_in_offset[i];
  for (i = 0; i < CAM_N_OUT; ++i) out[i] = out_buf + cam_out_offset[i];
  cam_nominal_inputs(in_buf);
  fin = fopen(argv[1], "rb");
  fout = fopen(argv[2], "wb");
  if (!fin || !fout || cam_init(&ws) != 0) return 3;
#ifdef CAM_MCU_CHECK
  CAM_SYST_RVR = CAM_SYST_MAX;
  CAM_SYST_CVR = 0;
  CAM_SYST_CSR = 7UL; /* enabled, the processor's clock, an exception at each wrap */
  ipt = cam_instructions_per_tick();
#endif
  while (fread(in_d, sizeof(double), CAM_N_IN_TOTAL, fin) == (size_t)CAM_N_IN_TOTAL) {
    for (i = 0; i < CAM_N_IN_TOTAL; ++i) in_buf[i] = (casadi_real)in_d[i];
#ifdef CAM_MCU_CHECK
    t0 = cam_ticks();
#endif
    status = cam_step(&ws, in, out);
#ifdef CAM_MCU_CHECK
    t0 = cam_ticks() - t0;
    if (t0 > worst) worst = t0;
#endif
    if (status < 0) {
      rc = 4;
      break;
    }
    for (i = 0; i < CAM_N_OUT_TOTAL; ++i) out_d[i] = (double)out_buf[i];
    if (fwrite(out_d, sizeof(double), CAM_N_OUT_TOTAL, fout) != (size_t)CAM_N_OUT_TOTAL) {
      rc = 5;
      break;
    }
  }
#ifdef CAM_MCU_CHECK
  printf("step_instructions_max %.0f\n", (double)worst * ipt);
  printf("instructions_per_tick %.3f\n", ipt);
  printf("stack_bytes_max %lu\n", cam_mcu_stack_max());
#endif
  cam_free(&ws);
  fclose(fin);
  if (fclose(fout) != 0) rc = 5;
  return rc;
}
