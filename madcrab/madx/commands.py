"""Names of MAD-X's element classes and of the commands madcrab recognises and skips.

Shared by the front end (a skipped command's arguments are read to its ``;`` whatever
their text, :mod:`madcrab.madx.parser`) and the interpreter.
"""

from __future__ import annotations

__all__ = ["MADX_CLASSES", "SKIPPED_COMMANDS", "is_skipped_command"]

#: MAD-X element classes (base types).
MADX_CLASSES = frozenset("""
drift quadrupole sbend rbend dipedge sextupole octupole multipole hkicker vkicker kicker
tkicker solenoid rfcavity crabcavity elseparator marker monitor hmonitor vmonitor
instrument placeholder collimator ecollimator rcollimator beambeam matrix srotation
yrotation xrotation translation changeref rfmultipole twcavity nllens wire hacdipole
vacdipole blmonitor
""".split())

#: Commands that compute or write something: recognised and skipped with a warning.
SKIPPED_COMMANDS = frozenset("""
twiss match endmatch vary constraint weight lmdif simplex jacobian migrad global gweight
ptc_create_universe ptc_create_layout ptc_twiss ptc_normal ptc_end ptc_track ptc_align
ptc_setswitch ptc_select ptc_knob ptc_printframes ptc_script ptc_observe ptc_start
ptc_track_end ptc_trackline ptc_dumpmaptable ptc_eplacement ptc_moments ptc_printparametric
ptc_setcavities ptc_setdebuglevel ptc_setaccel_method ptc_setexactmis ptc_setfringe
ptc_varyknob ptc_madx_interface ptc_read_errors ptc_refresh_k ptc_select_moment
survey select deselect plot setplot resplot value print printf show savebeta
save assign esave emit track run endtrack observe start dynap aperture sodd touschek ibs
coguess correct usemonitor usekick csave sxfread sxfwrite write readtable readmytable
create fill setvars setvars_lin setvars_const setvars_knob fill_knob sixtrack set
title help echo seterr delete dumpsequ shrink tabstring
copyfile removefile renamefile seqedit_select lmdif_old dumpseq sequence_select
beta0
""".split())


def is_skipped_command(name: str) -> bool:
    """True for a command madcrab does not execute (TWISS, MATCH, any ``ptc_*``, ...)."""
    return name in SKIPPED_COMMANDS or name.startswith("ptc_")
