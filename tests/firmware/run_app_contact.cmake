# Runs nldo_joint_controller with a "contact" section and checks the summary's contact part:
# exit 0, a "contact_events N ... listed=N not_listed=0" line with N > 0, and exactly N
# "contact_event time_us=... cycle=... onset|release level=... joint=... estimator=...
# isolated_link=... value=... threshold=..." lines, each onset's value above its threshold.
#   -DAPP=<exe> -DCONFIG=<json> -DWORK_DIR=<dir> -DCYCLES=<n>
file(REMOVE_RECURSE ${WORK_DIR})
file(MAKE_DIRECTORY ${WORK_DIR})
execute_process(COMMAND ${APP} --config ${CONFIG} --telemetry ${WORK_DIR}/telemetry.csv --allow-non-rt
                        --cycles ${CYCLES}
                WORKING_DIRECTORY ${WORK_DIR} OUTPUT_VARIABLE out ERROR_VARIABLE err RESULT_VARIABLE rc TIMEOUT 60)
message(STATUS "exit status ${rc}\nstdout:\n${out}")
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "expected exit 0, got ${rc}:\n${err}")
endif()
if(NOT out MATCHES "contact_events ([0-9]+) collision_onsets=[0-9]+ reactions=[0-9]+ listed=([0-9]+) not_listed=0\n")
  message(FATAL_ERROR "no contact_events line")
endif()
set(total ${CMAKE_MATCH_1})
set(listed ${CMAKE_MATCH_2})
if(total EQUAL 0 OR NOT total EQUAL listed)
  message(FATAL_ERROR "contact_events ${total}, listed ${listed}: expected equal and > 0")
endif()
string(REGEX MATCHALL "contact_event time_us=[0-9]+ cycle=[0-9]+ (onset|release) level=(contact|collision) (joint=[0-9]+|cartesian) estimator=[a-z]+ isolated_link=-?[0-9]+ value=[^ ]+ threshold=[^\n]+\n"
       lines "${out}")
list(LENGTH lines n)
if(NOT n EQUAL total)
  message(FATAL_ERROR "${n} well-formed contact_event lines for contact_events ${total}")
endif()
foreach(line IN LISTS lines)
  if(line MATCHES " onset .* value=([^ ]+) threshold=([^\n]+)")
    if(NOT CMAKE_MATCH_1 GREATER CMAKE_MATCH_2)
      message(FATAL_ERROR "an onset at or below its threshold: ${line}")
    endif()
  endif()
endforeach()
message(STATUS "${total} contact events listed")
