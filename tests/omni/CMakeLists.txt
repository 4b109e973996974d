# The PHANToM Omni backend over the simulated device and the real libraw1394 (issue 5).
if(TARGET nldo_omni)
  nldo_add_gtest(nldo_omni_tests SOURCES test_omni_protocol.cpp test_omni_loop.cpp
                 LIBS nldo::omni nldo_omni_device nldo::sim nldo_firmware)
endif()
