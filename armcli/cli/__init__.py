"""The ``armcli`` command line: :mod:`.app` declares the commands, :mod:`.options` what they share,
:mod:`.render` draws tables and views (the only rich importer), and one module per command family does the
work around the library."""
