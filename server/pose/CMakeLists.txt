handcast_module(pose SOURCES joint_sample.cpp forward_kinematics.cpp DEPS handcast_rig)
