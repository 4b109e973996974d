# Runs the host build of core_link_check and each QEMU image, and fails unless every
# "digest 0x..." line (float, double, Q16.16) is identical across all of them.
# -DHOST=<exe> -DQEMU=<qemu-system-arm> "-DIMAGES=machine=elf;machine=elf" [-DMIN_LINES=n]
# MIN_LINES: digest lines the host must print (default 3: core_link_check's float, double, Q).
if(NOT DEFINED MIN_LINES)
  set(MIN_LINES 3)
endif()
execute_process(COMMAND ${HOST} OUTPUT_VARIABLE host_out RESULT_VARIABLE host_rc)
if(NOT host_rc EQUAL 0)
  message(FATAL_ERROR "host run failed (${host_rc}):\n${host_out}")
endif()
string(REGEX MATCHALL "[^\n]*digest 0x[0-9a-f]+" host_lines "${host_out}")
list(LENGTH host_lines n)
if(n LESS MIN_LINES)
  message(FATAL_ERROR "expected ${MIN_LINES} digest lines from the host, got:\n${host_out}")
endif()
message(STATUS "host:\n${host_out}")
foreach(image IN LISTS IMAGES)
  string(REPLACE "=" ";" parts "${image}")
  list(GET parts 0 machine)
  list(GET parts 1 elf)
  execute_process(COMMAND ${QEMU} -M ${machine} -nographic -monitor none -serial none
                          -semihosting-config enable=on,target=native -kernel ${elf}
                  OUTPUT_VARIABLE out ERROR_VARIABLE out RESULT_VARIABLE rc TIMEOUT 30)  # semihosting writes to stderr
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "${machine} run failed (${rc}):\n${out}")
  endif()
  string(REGEX MATCHALL "[^\n]*digest 0x[0-9a-f]+" lines "${out}")
  if(NOT lines STREQUAL host_lines)
    message(FATAL_ERROR "digests differ between x86-64 and ${machine}:\nhost:\n${host_out}\n${machine}:\n${out}")
  endif()
  message(STATUS "${machine}: identical")
endforeach()
