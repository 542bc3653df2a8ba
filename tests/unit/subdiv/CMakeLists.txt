# The refinement checks "allocates nothing" (the counting operator new).
handcast_unit_test(subdiv DEPS handcast_subdiv handcast_rig COUNTS_ALLOCATIONS)
