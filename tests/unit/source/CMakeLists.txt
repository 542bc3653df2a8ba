handcast_unit_test(source DEPS handcast_source TinyGLTF::TinyGLTF
                   DEFINITIONS TINYGLTF_NO_INCLUDE_STB_IMAGE TINYGLTF_NO_INCLUDE_STB_IMAGE_WRITE)
