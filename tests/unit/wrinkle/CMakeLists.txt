# The finger test skins a real rig (heat weights, DQS) before wrinkling it.
handcast_unit_test(wrinkle
  DEPS handcast_wrinkle handcast_rig handcast_pose handcast_skin handcast_weights)
