nldo_add_gtest(nldo_hal_tests SOURCES test_control_loop.cpp LIBS nldo::sim nldo_hal nldo_firmware)
