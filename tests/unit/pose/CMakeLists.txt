handcast_unit_test(pose DEPS handcast_pose)
