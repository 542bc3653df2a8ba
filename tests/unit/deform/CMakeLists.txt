# RunDeform checks "allocates nothing" (the counting operator new).
handcast_unit_test(deform DEPS handcast_deform handcast_rig COUNTS_ALLOCATIONS)
