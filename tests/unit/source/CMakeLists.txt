handcast_unit_test(source DEPS handcast_source handcast_skin TinyGLTF::TinyGLTF
                   DEFINITIONS TINYGLTF_NO_INCLUDE_STB_IMAGE TINYGLTF_NO_INCLUDE_STB_IMAGE_WRITE)
