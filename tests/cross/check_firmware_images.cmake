# Runs check_no_malloc.cmake on every firmware image of one CPU; fails if any image fails.
#   cmake "-DCHECKS=scara_q16;scara_float;..." -DDIR=<firmware build dir> -DNM=... -DOBJDUMP=...
#         [-DSIZE=...] -DCHECKER=<check_no_malloc.cmake> -P check_firmware_images.cmake
# Each image must also contain main, Reset_Handler and SysTick_Handler (the firmware's own
# startup), so a wrong or stripped file cannot pass.
cmake_minimum_required(VERSION 3.22)
set(failed "")
foreach(app IN LISTS CHECKS)
  execute_process(
    COMMAND ${CMAKE_COMMAND} -DELF=${DIR}/nldo_fw_${app}.elf -DNM=${NM} -DOBJDUMP=${OBJDUMP}
            -DSIZE=${SIZE} "-DREQUIRE_SYMBOLS=main;Reset_Handler;SysTick_Handler" -P ${CHECKER}
    RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  message("---- nldo_fw_${app}.elf ----\n${out}${err}")
  if(NOT rc EQUAL 0)
    list(APPEND failed nldo_fw_${app}.elf)
  endif()
endforeach()
if(failed)
  message(FATAL_ERROR "firmware images failing the no-heap/no-exception check: ${failed}")
endif()
