handcast_module(pose SOURCES joint_sample.cpp forward_kinematics.cpp joint_poses.cpp DEPS handcast_rig)
