/* mps2-an386 (Cortex-M4F) as QEMU 7.2 models it (hw/arm/mps2.c; checked with the
 * monitor's `info mtree -f`): mps.ssram1, 4 MiB at 0x0000_0000, holds the vector
 * table, code and .rodata (the ~100 KB pack); mps.ssram23, 4 MiB at 0x2000_0000,
 * holds .data, .bss and the stack (cortex-m-rt puts the initial stack pointer at
 * the end of RAM: 4 MiB of stack, the firmware uses about 40 KiB of it). */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}
