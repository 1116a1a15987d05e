"""Plans built on sets: rest-to-rest retiming, chains of paths and roadmaps."""
