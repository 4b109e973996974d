# Static proof that a linked bare-metal image has no heap and no C++ exception runtime.
#
#   cmake -DELF=app.elf -DNM=arm-none-eabi-nm -DOBJDUMP=arm-none-eabi-objdump
#         [-DSIZE=arm-none-eabi-size] [-DREQUIRE_SYMBOLS="main;Reset_Handler"]
#         [-DEXPECT_VIOLATION=malloc] -P check_no_malloc.cmake
#
# Exit status 0 when the image is clean, non-zero (FATAL_ERROR) when it is not.
# With EXPECT_VIOLATION=<symbol> the script checks the checker: it runs itself on ELF and passes
# only if that run FAILS and names <symbol> as forbidden (the negative control).
#
# What fails the check, and why:
#   heap       malloc/free/calloc/realloc/memalign..., newlib's reentrant _malloc_r/_free_r...,
#              _sbrk/_sbrk_r, nano-malloc's state (__malloc_*), operator new/delete (_Znw*,
#              _Zna*, _Zdl*, _Zda*, any size_t mangling).
#   eh         the C++ exception runtime: every __cxa_* except __cxa_pure_virtual and
#              __cxa_deleted_virtual (so also __cxa_guard_* and __cxa_atexit, which
#              -fno-threadsafe-statics / -fno-use-cxa-atexit must have removed),
#              __gxx_personality_v0, _Unwind_Resume; sections .gcc_except_table (the LSDAs of
#              try/catch and cleanups: only code compiled with exceptions has them) and .eh_frame.
#   rtti       typeinfo objects and names (_ZTI*, _ZTS*): -fno-rtti code emits none.
#   stdio      newlib printf/puts/fwrite machinery (its buffers and __sinit call malloc).
# What is only reported:
#   .ARM.exidx / .ARM.extab and the EHABI personality routines __aeabi_unwind_cpp_pr0/1/2.
#   -fno-exceptions does not stop libgcc/newlib objects, which are built with unwind tables,
#   from bringing their index entries (and pr0) along, e.g. with the 64-bit division helpers.
#   These are unwind tables for a debugger or a backtrace, not an exception runtime: with no
#   personality routine for C++ (__gxx_personality_v0), no __cxa_throw and no LSDA nothing can
#   throw or catch, so failing on them would be a false alarm.

cmake_minimum_required(VERSION 3.22)  # script mode: policies (IN_LIST) as in the project

foreach(var ELF NM OBJDUMP)
  if(NOT DEFINED ${var} OR "${${var}}" STREQUAL "")
    message(FATAL_ERROR "check_no_malloc: -D${var}=... is required")
  endif()
endforeach()
if(NOT EXISTS "${ELF}")
  message(FATAL_ERROR "check_no_malloc: ${ELF} does not exist (did the cross build run?)")
endif()

# --- negative-control mode: the checker must fail on this image, naming the expected symbol ---
if(DEFINED EXPECT_VIOLATION AND NOT "${EXPECT_VIOLATION}" STREQUAL "")
  execute_process(
    COMMAND ${CMAKE_COMMAND} -DELF=${ELF} -DNM=${NM} -DOBJDUMP=${OBJDUMP}
            "-DREQUIRE_SYMBOLS=${REQUIRE_SYMBOLS}" -P ${CMAKE_CURRENT_LIST_FILE}
    RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  set(all "${out}${err}")
  message("---- checker output on ${ELF} ----\n${all}---- end of checker output ----")
  if(rc EQUAL 0)
    message(FATAL_ERROR "check_no_malloc: NEGATIVE CONTROL BROKEN: the checker passed on "
                        "${ELF}, which must contain ${EXPECT_VIOLATION}")
  endif()
  string(REGEX REPLACE "([][+.*()^$?|\\\\])" "\\\\\\1" escaped "${EXPECT_VIOLATION}")
  if(NOT all MATCHES "forbidden symbol: ${escaped} \\(")
    message(FATAL_ERROR "check_no_malloc: NEGATIVE CONTROL BROKEN: the checker failed "
                        "(exit ${rc}) but did not report ${EXPECT_VIOLATION}")
  endif()
  message(STATUS "check_no_malloc: negative control ok: the checker rejects ${ELF} "
                 "(exit ${rc}) and names ${EXPECT_VIOLATION}")
  return()
endif()

# --- symbols -------------------------------------------------------------------------------
# nm -P: "name type [value size]" per line; defined and undefined symbols both count.
execute_process(COMMAND ${NM} -P ${ELF} RESULT_VARIABLE rc OUTPUT_VARIABLE nm_out ERROR_VARIABLE nm_err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "check_no_malloc: ${NM} failed on ${ELF}: ${nm_err}")
endif()
string(REGEX REPLACE "\n$" "" nm_out "${nm_out}")
string(REPLACE ";" "\\;" nm_out "${nm_out}")
string(REPLACE "\n" ";" nm_lines "${nm_out}")
set(symbols "")
foreach(line IN LISTS nm_lines)
  if(line MATCHES "^([^ ]+) [A-Za-z?-]")
    list(APPEND symbols "${CMAKE_MATCH_1}")
  endif()
endforeach()
list(LENGTH symbols symbol_count)

if(NOT DEFINED REQUIRE_SYMBOLS OR "${REQUIRE_SYMBOLS}" STREQUAL "")
  set(REQUIRE_SYMBOLS main)
endif()
foreach(required IN LISTS REQUIRE_SYMBOLS)
  if(NOT required IN_LIST symbols)
    message(FATAL_ERROR "check_no_malloc: ${ELF} (${symbol_count} symbols) lacks '${required}', "
                        "which REQUIRE_SYMBOLS expects: wrong or stripped file, or a build setting "
                        "changed (NDEBUG drops __assert_func). Without it the check proves nothing.")
  endif()
endforeach()

set(heap_names
  malloc free calloc realloc reallocf memalign posix_memalign aligned_alloc valloc pvalloc
  mallinfo malloc_usable_size
  _malloc_r _free_r _calloc_r _realloc_r _reallocf_r _memalign_r _valloc_r _pvalloc_r
  _malloc_usable_size_r _mallinfo_r _sbrk _sbrk_r sbrk
  __malloc_av_ __malloc_free_list __malloc_sbrk_start __malloc_lock __malloc_unlock)
set(heap_regex "^_Z(n[wa]|d[la])")  # operator new/new[]/delete/delete[], every overload
set(eh_names __gxx_personality_v0 __gxx_personality_sj0 _Unwind_Resume _Unwind_RaiseException)
set(eh_regex "^__cxa_")
set(eh_allowed __cxa_pure_virtual __cxa_deleted_virtual)
set(rtti_regex "^_ZT[IS]")
set(stdio_names
  printf fprintf iprintf fiprintf sprintf snprintf siprintf sniprintf vprintf vfprintf
  vfiprintf vsnprintf puts fputs fputc putchar fwrite fflush
  _printf_r _fprintf_r _vfprintf_r _vfiprintf_r _svfprintf_r _svfiprintf_r _puts_r _fputs_r
  _fwrite_r _fflush_r __sfvwrite_r __swsetup_r __sinit __sfp __smakebuf_r)

set(violations "")
set(unwind_info "")
foreach(sym IN LISTS symbols)
  set(category "")
  if(sym IN_LIST heap_names OR sym MATCHES "${heap_regex}")
    set(category heap)
  elseif(sym IN_LIST eh_names OR (sym MATCHES "${eh_regex}" AND NOT sym IN_LIST eh_allowed))
    set(category "C++ exception runtime")
  elseif(sym MATCHES "${rtti_regex}")
    set(category RTTI)
  elseif(sym IN_LIST stdio_names)
    set(category "stdio (allocates)")
  elseif(sym MATCHES "^__aeabi_unwind_cpp_pr[012]$")
    list(APPEND unwind_info "${sym}")
  endif()
  if(category)
    list(APPEND violations "forbidden symbol: ${sym} (${category})")
  endif()
endforeach()

# --- sections ------------------------------------------------------------------------------
execute_process(COMMAND ${OBJDUMP} -h ${ELF} RESULT_VARIABLE rc OUTPUT_VARIABLE sections ERROR_VARIABLE od_err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "check_no_malloc: ${OBJDUMP} -h failed on ${ELF}: ${od_err}")
endif()
# Lines: "  3 .name  size  vma  lma  offset  align"
string(REPLACE "\n" ";" section_lines "${sections}")
foreach(line IN LISTS section_lines)
  if(line MATCHES "^ *[0-9]+ ([^ ]+) +([0-9a-fA-F]+) ")
    set(name "${CMAKE_MATCH_1}")
    math(EXPR size "0x${CMAKE_MATCH_2}")
    if(name STREQUAL ".gcc_except_table" OR name MATCHES "^\\.gcc_except_table\\.")
      list(APPEND violations "forbidden section: ${name} (${size} bytes of C++ exception tables)")
    elseif(name STREQUAL ".eh_frame" AND size GREATER 0)
      list(APPEND violations "forbidden section: ${name} (${size} bytes of DWARF unwind tables)")
    elseif(name MATCHES "^\\.ARM\\.ex(idx|tab)")
      list(APPEND unwind_info "${name} ${size} bytes")
    endif()
  endif()
endforeach()

if(SIZE)
  execute_process(COMMAND ${SIZE} ${ELF} OUTPUT_VARIABLE size_out ERROR_QUIET)
  message("${size_out}")
endif()
if(unwind_info)
  string(REPLACE ";" ", " unwind_info "${unwind_info}")
  message(STATUS "check_no_malloc: unwind tables from libgcc/newlib (allowed): ${unwind_info}")
else()
  message(STATUS "check_no_malloc: no .ARM.exidx/.ARM.extab, no EHABI personality routine")
endif()

list(LENGTH violations violation_count)
if(violation_count GREATER 0)
  string(REPLACE ";" "\n  " report "${violations}")
  message("check_no_malloc: ${ELF}:\n  ${report}")
  message(FATAL_ERROR "check_no_malloc: ${violation_count} violation(s) in ${ELF}")
endif()
message(STATUS "check_no_malloc: ${ELF}: ${symbol_count} symbols, no heap, no C++ exception "
               "runtime, no RTTI, no stdio")
