handcast_unit_test(skin DEPS handcast_skin handcast_pose handcast_weights)

# The skinning tests once more on the portable scalar path (the default run takes AVX2 where
# the CPU has it), so both paths are held to the same assertions.
add_test(NAME skin_scalar_path COMMAND test_skin WORKING_DIRECTORY ${HANDCAST_TESTS_BINARY_DIR})
set_tests_properties(skin_scalar_path PROPERTIES ENVIRONMENT HANDCAST_SKIN_SCALAR=1 LABELS unit)
