/* Sections shared by the board scripts (which define the FLASH and RAM regions and
 * FW_STACK_SIZE, then INCLUDE this file). Flash: vectors, code, const tables, .data image.
 * RAM: .data, .bss, then the stack at the top; the link fails if they do not fit. */
ENTRY(fw_reset_handler)

SECTIONS
{
    .text : {
        KEEP(*(.vectors))
        *(.text .text.*)
        *(.rodata .rodata.*)
        . = ALIGN(4);
    } > FLASH

    .ARM.exidx : {
        *(.ARM.exidx* .gnu.linkonce.armexidx.*)
    } > FLASH

    .data : {
        . = ALIGN(4);
        fw_data_start = .;
        *(.data .data.*)
        . = ALIGN(4);
        fw_data_end = .;
    } > RAM AT > FLASH
    fw_data_load = LOADADDR(.data);

    .bss (NOLOAD) : {
        . = ALIGN(4);
        fw_bss_start = .;
        *(.bss .bss.* COMMON)
        . = ALIGN(4);
        fw_bss_end = .;
    } > RAM

    fw_stack_top = ORIGIN(RAM) + LENGTH(RAM);
    fw_stack_limit = fw_stack_top - FW_STACK_SIZE;
    ASSERT(fw_bss_end <= fw_stack_limit, "firmware: .data + .bss + stack do not fit in RAM")

}
