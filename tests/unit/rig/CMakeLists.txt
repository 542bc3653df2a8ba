handcast_unit_test(rig DEPS handcast_rig TinyGLTF::TinyGLTF nlohmann_json::nlohmann_json
                   DEFINITIONS TINYGLTF_NO_INCLUDE_STB_IMAGE TINYGLTF_NO_INCLUDE_STB_IMAGE_WRITE)
