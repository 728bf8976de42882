/* STM32F405RG (the netduinoplus2 board QEMU emulates, and common CubeSat OBCs):
   1 MiB flash, 128 KiB SRAM1+SRAM2 (the 64 KiB CCM is not used). */
MEMORY
{
  FLASH : ORIGIN = 0x08000000, LENGTH = 1024K
  RAM   : ORIGIN = 0x20000000, LENGTH = 128K
}
