"""Built-in behaviours (node types) and controllers, registered as ordinary plugins."""
