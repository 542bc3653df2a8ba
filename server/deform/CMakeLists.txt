# The geometry half of the frame pipeline: it ties pose, skin, subdiv and wrinkle together (and
# nothing else does). Rig set-up (weights, wrinkle curves, parameters from the rig JSON) too.
handcast_module(deform
  SOURCES deform_plan.cpp rig_setup.cpp
  DEPS handcast_pose handcast_skin handcast_subdiv handcast_wrinkle handcast_weights)
