"""Pictures of maps: PNG renders of semantic meshes."""
