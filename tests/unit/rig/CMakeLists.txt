handcast_unit_test(rig DEPS handcast_rig)
