handcast_unit_test(pose DEPS handcast_pose TinyGLTF::TinyGLTF
                   DEFINITIONS TINYGLTF_NO_INCLUDE_STB_IMAGE TINYGLTF_NO_INCLUDE_STB_IMAGE_WRITE)
