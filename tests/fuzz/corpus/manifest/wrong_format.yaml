scan2mesh_manifest: 99
