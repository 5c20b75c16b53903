# tests/server_tests.cmake: the job service's tests (included by tests/CMakeLists.txt):
# the SQLite store, the queue and the HTTP API over real loopback sockets.
if(TARGET mps_http)
  add_executable(mps_server_tests
    ${CMAKE_CURRENT_LIST_DIR}/test_main.cpp
    ${CMAKE_CURRENT_LIST_DIR}/test_store.cpp
    ${CMAKE_CURRENT_LIST_DIR}/test_server.cpp
    ${CMAKE_CURRENT_LIST_DIR}/test_server_limits.cpp
    ${CMAKE_CURRENT_LIST_DIR}/test_http_core.cpp
    ${CMAKE_CURRENT_LIST_DIR}/test_slurm.cpp
    ${CMAKE_CURRENT_LIST_DIR}/json_probe.cpp
  )
  find_package(SQLite3 REQUIRED)
  target_link_libraries(mps_server_tests PRIVATE mps_http mps_http_client SQLite::SQLite3 nlohmann_json::nlohmann_json Catch2::Catch2)
  target_compile_definitions(mps_server_tests PRIVATE MPS_BIN_DIR="${CMAKE_BINARY_DIR}/bin")
  add_dependencies(mps_server_tests mps-server)  # the SIGKILL test runs the real binary
  catch_discover_tests(mps_server_tests)
endif()

# The adversarial set (scripts/adversarial.py, docs/reliability.md): real mps-server
# processes on loopback, every attack bounded; fails if any answer is not the expected one.
find_package(Python3 COMPONENTS Interpreter)
if(TARGET mps-server AND Python3_Interpreter_FOUND)
  add_test(NAME adversarial
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_SOURCE_DIR}/scripts/adversarial.py
            --server $<TARGET_FILE:mps-server>)
  set_tests_properties(adversarial PROPERTIES TIMEOUT 300 LABELS adversarial)
else()
  message(STATUS "adversarial test: skipped (no python3)")
endif()
