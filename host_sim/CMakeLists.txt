# Host-only code: plant models, the paper's studies, the design tool.
add_library(nldo_sim INTERFACE)
add_library(nldo::sim ALIAS nldo_sim)
target_include_directories(nldo_sim INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(nldo_sim INTERFACE nldo::nldo)
