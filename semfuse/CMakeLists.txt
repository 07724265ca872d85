# Modules in dependency order: a module links only those above it.
add_subdirectory(core)
add_subdirectory(geometry)
add_subdirectory(io)
add_subdirectory(sim)
add_subdirectory(perception)
add_subdirectory(fusion)
add_subdirectory(eval)
add_subdirectory(pipeline)
