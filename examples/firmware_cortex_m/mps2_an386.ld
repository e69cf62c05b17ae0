/* QEMU mps2-an386 (Cortex-M4F): code in ZBT SSRAM1 at 0x00000000 (4 MiB), data in SSRAM2 at
 * 0x20000000 (4 MiB, of which we use 64 KiB). */
MEMORY
{
    FLASH (rx) : ORIGIN = 0x00000000, LENGTH = 4M
    RAM (rwx)  : ORIGIN = 0x20000000, LENGTH = 64K
}
FW_STACK_SIZE = 8K;
INCLUDE sections.ld
