# owned by the CLI work
