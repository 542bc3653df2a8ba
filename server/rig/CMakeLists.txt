handcast_module(rig
  SOURCES skeleton.cpp joint_roles.cpp rig.cpp webxr_joints.cpp builtin_finger.cpp gltf_loader.cpp assimp_loader.cpp rig_config.cpp rig_import.cpp joint_frames.cpp
  DEPS handcast_mesh nlohmann_json::nlohmann_json
  PRIVATE_DEPS TinyGLTF::TinyGLTF assimp::assimp spdlog::spdlog)
# Debian's libtinygltf is built with its own stb; we only need the declarations.
target_compile_definitions(handcast_rig PRIVATE TINYGLTF_NO_INCLUDE_STB_IMAGE
                           TINYGLTF_NO_INCLUDE_STB_IMAGE_WRITE)
