# Shaped links and slow devices, the real server and viewer (scripts, tests/netns/*.sh): flow
# control and adaptive level of detail (PROTOCOL.md section 7). Latency and frame-rate bounds
# over seconds, so each runs alone (RUN_SERIAL). thin_link needs root (two network namespaces,
# a veth pair, tc tbf); without them it reports itself skipped (77). Their JSON and logs:
# <build>/test-artifacts/thin-link, slow-consumer.
set(environment "")
if(HANDCAST_PYTHON3)
  set(environment "PYTHON=${HANDCAST_PYTHON3}")
endif()
foreach(t thin_link slow_consumer)
  string(REPLACE "_" "-" artifacts ${t})
  add_test(NAME ${t}
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/${t}_test.sh --server $<TARGET_FILE:handcast-server>
            --view $<TARGET_FILE:handcast-view> --out ${CMAKE_BINARY_DIR}/test-artifacts/${artifacts})
  set_tests_properties(${t} PROPERTIES LABELS integration RUN_SERIAL TRUE SKIP_RETURN_CODE 77
                       ENVIRONMENT "${environment}")
endforeach()
# About 65 s and 40 s; a stalled viewer is killed after its run's seconds + 30 s.
set_tests_properties(thin_link PROPERTIES TIMEOUT 240)
set_tests_properties(slow_consumer PROPERTIES TIMEOUT 150)
