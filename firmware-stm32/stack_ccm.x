/* The flight firmware's stack (and with it the application and its filter, which
   live in `idle`'s frame) in the core-coupled RAM; statics stay in SRAM. */
_stack_start = ORIGIN(CCMRAM) + LENGTH(CCMRAM);
