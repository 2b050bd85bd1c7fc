/* The example's chip: an STM32F405-class Cortex-M4F (1 MiB flash, 128 KiB
   of main RAM). A port puts its own chip's here. */
MEMORY
{
  FLASH : ORIGIN = 0x08000000, LENGTH = 1024K
  RAM   : ORIGIN = 0x20000000, LENGTH = 128K
}
