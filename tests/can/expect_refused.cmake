# nldo_can_busload on a machine that cannot meet its period: exit 3 and the refusal text.
execute_process(COMMAND ${CLI} ${CONFIG} RESULT_VARIABLE rc OUTPUT_VARIABLE out)
message("${out}")
if(NOT rc EQUAL 3)
  message(FATAL_ERROR "expected exit 3, got ${rc}")
endif()
if(NOT out MATCHES "load 128\\.3 %  DOES NOT FIT" OR NOT out MATCHES "verdict: REFUSED")
  message(FATAL_ERROR "refusal text missing")
endif()
