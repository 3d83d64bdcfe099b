"""glTF 2.0 models: reading (pygltflib), the node hierarchy, skins, clips and their sampling."""
