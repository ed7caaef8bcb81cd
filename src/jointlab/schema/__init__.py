"""One schema for every file jointlab reads (pydantic v2): the shared sections defined once
(:mod:`jointlab.schema.sections`), every file kind composed from them (:mod:`jointlab.schema.kinds`),
pydantic's errors turned into jointlab's one-line ConfigError in one place
(:func:`jointlab.schema.core.validate`), and the key reference ``docs/files.md`` generated from
the models (``python -m jointlab.schema.docs``)."""

from jointlab.schema.core import (SEED_MAX, Doc, Section, check_name, check_number, check_seed, is_number, is_whole,
                                  validate, validate_value)
from jointlab.schema.kinds import BENCH, KINDS, CalibrationFile, ExperimentFile, SweepFile, TuneFile, kind_of

__all__ = ["SEED_MAX", "Doc", "Section", "check_name", "check_number", "check_seed", "is_number", "is_whole", "validate",
           "validate_value", "BENCH", "KINDS", "CalibrationFile", "ExperimentFile", "SweepFile", "TuneFile", "kind_of"]
