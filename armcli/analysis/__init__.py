"""Analysis: the statistics (:mod:`.stats`, pure), the analysis of a trials table (:mod:`.analyse`), its
figures (:mod:`.figures`, the only matplotlib importer) and the report's files (:mod:`.documents`)."""
