"""The simulation: world layout, the pymunk world (:mod:`.world`, the only pymunk importer), trial logic,
the arm controller, the session loop and the scripted participants. Pure apart from :mod:`.world`."""
