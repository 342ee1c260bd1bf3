# owned by the importer work
