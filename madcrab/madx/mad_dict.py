"""MAD-X 5.09.03's dictionary: its element classes and commands with their
attributes (generated; do not edit).

The ``element_def`` and ``command_def`` strings of MAD-X's ``src/mad_dict.c``, read
from the MAD-X 5.09.03 library of cpymad (``cpymad/libmadx*.so``) by
``python -m madcrab.madx.dictionary LIBRARY VERSION``. Each definition:
``attribute:type`` with type ``l`` logical, ``i`` integer, ``r`` real, ``s`` string,
``c`` constraint, upper case for an array (a default in braces). The particles
(``data`` definitions) are left out. Read by :mod:`madcrab.madx.dictionary`.
"""

MADX_VERSION = '5.09.03'

#: element class -> its attributes
ELEMENTS: dict[str, str] = {
    'drift': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r slice:i magnet:i slot_id:i '
        'assembly_id:i mech_sep:r v_pos:r model:i method:i exact:i nst:i from:s '
        'type:s rbend_length:s fringe:i kill_ent_fringe:l kill_exi_fringe:l tilt:r '
        'dx:r dy:r ds:r dtheta:r dphi:r dpsi:r aper_tilt:r comments:s'),
    'rbend': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r angle:r tilt:r k0:r k0s:r k1:r '
        'k1s:r e1:r e2:r k2:r k2s:r h1:r h2:r hgap:r fint:r fintx:r k3:r k3s:r ktap:r '
        'fcsr:r mech_sep:r v_pos:r aperture:R aper_offset:R aper_tol:R aper_vx:R '
        'aper_vy:R knl:R ksl:R magnet:i slot_id:i assembly_id:i slice:i thick:l '
        'model:i method:i exact:i nst:i apertype:s from:s type:s true_rbend:l '
        'fringe:i kill_ent_fringe:l kill_exi_fringe:l f1:r f2:r frngmax:i dx:r dy:r '
        'ds:r dtheta:r dphi:r dpsi:r slice_straight:l aper_tilt:r add_angle:R '
        'comments:s'),
    'sbend': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r angle:r tilt:r k0:r k0s:r k1:r '
        'k1s:r e1:r e2:r k2:r k2s:r h1:r h2:r hgap:r fint:r fintx:r k3:r k3s:r ktap:r '
        'fcsr:r mech_sep:r v_pos:r aperture:R aper_offset:R aper_tol:R aper_vx:R '
        'aper_vy:R knl:R ksl:R magnet:i slot_id:i assembly_id:i slice:i thick:l '
        'model:i method:i exact:i nst:i apertype:s from:s type:s fringe:i '
        'kill_ent_fringe:l kill_exi_fringe:l f1:r f2:r frngmax:i dx:r dy:r ds:r '
        'dtheta:r dphi:r dpsi:r slice_straight:l aper_tilt:r comments:s'),
    'matrix': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r kick1:r kick2:r kick3:r kick4:r '
        'kick5:r kick6:r rm11:r rm12:r rm13:r rm14:r rm15:r rm16:r rm21:r rm22:r '
        'rm23:r rm24:r rm25:r rm26:r rm31:r rm32:r rm33:r rm34:r rm35:r rm36:r rm41:r '
        'rm42:r rm43:r rm44:r rm45:r rm46:r rm51:r rm52:r rm53:r rm54:r rm55:r rm56:r '
        'rm61:r rm62:r rm63:r rm64:r rm65:r rm66:r tm111:r tm112:r tm113:r tm114:r '
        'tm115:r tm116:r tm121:r tm122:r tm123:r tm124:r tm125:r tm126:r tm131:r '
        'tm132:r tm133:r tm134:r tm135:r tm136:r tm141:r tm142:r tm143:r tm144:r '
        'tm145:r tm146:r tm151:r tm152:r tm153:r tm154:r tm155:r tm156:r tm161:r '
        'tm162:r tm163:r tm164:r tm165:r tm166:r tm211:r tm212:r tm213:r tm214:r '
        'tm215:r tm216:r tm221:r tm222:r tm223:r tm224:r tm225:r tm226:r tm231:r '
        'tm232:r tm233:r tm234:r tm235:r tm236:r tm241:r tm242:r tm243:r tm244:r '
        'tm245:r tm246:r tm251:r tm252:r tm253:r tm254:r tm255:r tm256:r tm261:r '
        'tm262:r tm263:r tm264:r tm265:r tm266:r tm311:r tm312:r tm313:r tm314:r '
        'tm315:r tm316:r tm321:r tm322:r tm323:r tm324:r tm325:r tm326:r tm331:r '
        'tm332:r tm333:r tm334:r tm335:r tm336:r tm341:r tm342:r tm343:r tm344:r '
        'tm345:r tm346:r tm351:r tm352:r tm353:r tm354:r tm355:r tm356:r tm361:r '
        'tm362:r tm363:r tm364:r tm365:r tm366:r tm411:r tm412:r tm413:r tm414:r '
        'tm415:r tm416:r tm421:r tm422:r tm423:r tm424:r tm425:r tm426:r tm431:r '
        'tm432:r tm433:r tm434:r tm435:r tm436:r tm441:r tm442:r tm443:r tm444:r '
        'tm445:r tm446:r tm451:r tm452:r tm453:r tm454:r tm455:r tm456:r tm461:r '
        'tm462:r tm463:r tm464:r tm465:r tm466:r tm511:r tm512:r tm513:r tm514:r '
        'tm515:r tm516:r tm521:r tm522:r tm523:r tm524:r tm525:r tm526:r tm531:r '
        'tm532:r tm533:r tm534:r tm535:r tm536:r tm541:r tm542:r tm543:r tm544:r '
        'tm545:r tm546:r tm551:r tm552:r tm553:r tm554:r tm555:r tm556:r tm561:r '
        'tm562:r tm563:r tm564:r tm565:r tm566:r tm611:r tm612:r tm613:r tm614:r '
        'tm615:r tm616:r tm621:r tm622:r tm623:r tm624:r tm625:r tm626:r tm631:r '
        'tm632:r tm633:r tm634:r tm635:r tm636:r tm641:r tm642:r tm643:r tm644:r '
        'tm645:r tm646:r tm651:r tm652:r tm653:r tm654:r tm655:r tm656:r tm661:r '
        'tm662:r tm663:r tm664:r tm665:r tm666:r from:s type:s magnet:i slot_id:i '
        'assembly_id:i mech_sep:r v_pos:r model:i method:i exact:i nst:i fringe:i '
        'kill_ent_fringe:l kill_exi_fringe:l dx:r dy:r ds:r dtheta:r dphi:r dpsi:r '
        'aper_tilt:r time_var:l comments:s'),
    'quadrupole': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r tilt:r k1:r k1s:r ktap:r '
        'mech_sep:r v_pos:r aperture:R aper_offset:R aper_tol:R aper_vx:R aper_vy:R '
        'knl:R ksl:R slice:i thick:l magnet:i slot_id:i assembly_id:i model:i '
        'method:i exact:i nst:i from:s type:s apertype:s fringe:i kill_ent_fringe:l '
        'kill_exi_fringe:l e1:r e2:r f1:r f2:r h1:r h2:r fint:r fintx:r hgap:r '
        'frngmax:i dx:r dy:r ds:r dtheta:r dphi:r dpsi:r aper_tilt:r k0:r comments:s'),
    'sextupole': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r tilt:r k2:r k2s:r ktap:r '
        'mech_sep:r v_pos:r aperture:R aper_offset:R aper_tol:R aper_vx:R aper_vy:R '
        'knl:R ksl:R magnet:i slice:i slot_id:i assembly_id:i model:i method:i '
        'exact:i nst:i apertype:s from:s type:s fringe:i kill_ent_fringe:l '
        'kill_exi_fringe:l e1:r e2:r f1:r f2:r h1:r h2:r fint:r fintx:r hgap:r '
        'frngmax:i dx:r dy:r ds:r dtheta:r dphi:r dpsi:r aper_tilt:r comments:s'),
    'octupole': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r tilt:r k3:r k3s:r ktap:r '
        'mech_sep:r v_pos:r knl:R ksl:R aperture:R aper_offset:R aper_tol:R aper_vx:R '
        'aper_vy:R slice:i magnet:i slot_id:i assembly_id:i model:i method:i exact:i '
        'nst:i from:s type:s apertype:s fringe:i kill_ent_fringe:l kill_exi_fringe:l '
        'e1:r e2:r f1:r f2:r h1:r h2:r fint:r fintx:r hgap:r frngmax:i dx:r dy:r ds:r '
        'dtheta:r dphi:r dpsi:r aper_tilt:r comments:s'),
    'multipole': (
        'at:r l:r noise:r noisemax:i npeak:R ntune:R nlag:R kmax:r kmin:r calib:r '
        'polarity:r tilt:r lrad:r knl:R ksl:R ktap:r angle:r apertype:s aperture:R '
        'aper_offset:R aper_tol:R aper_vx:R aper_vy:R slot_id:i assembly_id:i '
        'mech_sep:r v_pos:r magnet:i model:i method:i exact:i nst:i from:s type:s '
        'fringe:i frngmax:i kill_ent_fringe:l kill_exi_fringe:l ksi:r dx:r dy:r ds:r '
        'dtheta:r dphi:r dpsi:r aper_tilt:r time_var:l comments:s'),
    'solenoid': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r lrad:r ks:r ksi:r knl:R ksl:R '
        'slice:i thick:l apertype:s aperture:R aper_offset:R aper_tol:R aper_vx:R '
        'aper_vy:R magnet:i slot_id:i assembly_id:i mech_sep:r v_pos:r model:i '
        'method:i xtilt:r rot_start:r exact:i nst:i from:s type:s fringe:i '
        'kill_ent_fringe:l kill_exi_fringe:l f1:r f2:r fint:r fintx:r hgap:r '
        'frngmax:i dx:r dy:r ds:r dtheta:r dphi:r dpsi:r aper_tilt:r comments:s'),
    'rfcavity': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r volt:r lag:r freq:r lagtap:r '
        'betrf:r pg:r shunt:r tfill:r eloss:r volterr:r lagerr:r modulationq:r '
        'ramp1:i ramp2:i ramp3:i ramp4:i binmax:r mech_sep:r v_pos:r aperture:R '
        'aper_offset:R aper_tol:R aper_vx:R aper_vy:R harmon:i nbin:i magnet:i '
        'slot_id:i assembly_id:i model:i method:i exact:i nst:i n_bessel:i from:s '
        'type:s lfile:s tfile:s apertype:s fringe:i kill_ent_fringe:l '
        'kill_exi_fringe:l dx:r dy:r ds:r dtheta:r dphi:r dpsi:r aper_tilt:r '
        'no_cavity_totalpath:l time_var:l comments:s'),
    'elseparator': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r tilt:r ex:r ey:r ex_l:r ey_l:r '
        'lrad:r mech_sep:r v_pos:r aperture:R aper_offset:R aper_tol:R aper_vx:R '
        'aper_vy:R slice:i magnet:i slot_id:i assembly_id:i model:i method:i exact:i '
        'nst:i from:s type:s apertype:s fringe:i kill_ent_fringe:l kill_exi_fringe:l '
        'dx:r dy:r ds:r dtheta:r dphi:r dpsi:r aper_tilt:r comments:s'),
    'srotation': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r apertype:s aperture:R '
        'aper_offset:R aper_tol:R aper_vx:R aper_vy:R angle:r slot_id:i assembly_id:i '
        'mech_sep:r v_pos:r magnet:i model:i method:i exact:i nst:i from:s type:s '
        'fringe:i kill_ent_fringe:l kill_exi_fringe:l dx:r dy:r ds:r dtheta:r dphi:r '
        'dpsi:r aper_tilt:r comments:s'),
    'yrotation': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r apertype:s aperture:R '
        'aper_offset:R aper_tol:R aper_vx:R aper_vy:R angle:r slot_id:i assembly_id:i '
        'mech_sep:r v_pos:r magnet:i model:i method:i exact:i nst:i from:s type:s '
        'fringe:i kill_ent_fringe:l kill_exi_fringe:l dx:r dy:r ds:r dtheta:r dphi:r '
        'dpsi:r aper_tilt:r comments:s'),
    'xrotation': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r apertype:s aperture:R '
        'aper_offset:R aper_tol:R aper_vx:R aper_vy:R angle:r slot_id:i assembly_id:i '
        'mech_sep:r v_pos:r magnet:i model:i method:i exact:i nst:i from:s type:s '
        'fringe:i kill_ent_fringe:l kill_exi_fringe:l dx:r dy:r ds:r dtheta:r dphi:r '
        'dpsi:r aper_tilt:r comments:s'),
    'hkicker': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r tilt:r lrad:r kick:r hkick:r '
        'chkick:r chflag:i slice:i sinkick:i sinpeak:r sintune:r sinphase:r '
        'apertype:s aperture:R aper_offset:R aper_tol:R aper_vx:R aper_vy:R magnet:i '
        'slot_id:i assembly_id:i mech_sep:r v_pos:r model:i method:i exact:i nst:i '
        'from:s type:s fringe:i frngmax:i kill_ent_fringe:l kill_exi_fringe:l dx:r '
        'dy:r ds:r dtheta:r dphi:r dpsi:r aper_tilt:r comments:s'),
    'kicker': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r tilt:r lrad:r hkick:r vkick:r '
        'chkick:r cvkick:r chflag:i cvflag:i slice:i sinkick:i sinpeak:r sintune:r '
        'sinphase:r apertype:s aperture:R aper_offset:R aper_tol:R aper_vx:R '
        'aper_vy:R magnet:i slot_id:i assembly_id:i mech_sep:r v_pos:r model:i '
        'method:i exact:i nst:i from:s type:s fringe:i frngmax:i kill_ent_fringe:l '
        'kill_exi_fringe:l dx:r dy:r ds:r dtheta:r dphi:r dpsi:r aper_tilt:r '
        'comments:s'),
    'vkicker': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r tilt:r lrad:r kick:r vkick:r '
        'cvkick:r cvflag:i magnet:i slice:i sinkick:i sinpeak:r sintune:r sinphase:r '
        'from:s type:s apertype:s aperture:R aper_offset:R aper_tol:R aper_vx:R '
        'aper_vy:R slot_id:i assembly_id:i mech_sep:r v_pos:r model:i method:i '
        'exact:i nst:i fringe:i frngmax:i kill_ent_fringe:l kill_exi_fringe:l dx:r '
        'dy:r ds:r dtheta:r dphi:r dpsi:r aper_tilt:r comments:s'),
    'hmonitor': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r tilt:r lrad:r apertype:s '
        'aperture:R aper_offset:R aper_tol:R aper_vx:R aper_vy:R magnet:i slot_id:i '
        'assembly_id:i mech_sep:r v_pos:r model:i method:i exact:i nst:i from:s '
        'type:s fringe:i kill_ent_fringe:l kill_exi_fringe:l dx:r dy:r ds:r dtheta:r '
        'dphi:r dpsi:r aper_tilt:r comments:s'),
    'monitor': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r tilt:r lrad:r magnet:i apertype:s '
        'aperture:R aper_offset:R aper_tol:R aper_vx:R aper_vy:R slot_id:i '
        'assembly_id:i mech_sep:r v_pos:r model:i method:i exact:i nst:i from:s '
        'type:s fringe:i kill_ent_fringe:l kill_exi_fringe:l dx:r dy:r ds:r dtheta:r '
        'dphi:r dpsi:r aper_tilt:r comments:s'),
    'vmonitor': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r tilt:r lrad:r apertype:s '
        'aperture:R aper_offset:R aper_tol:R aper_vx:R aper_vy:R magnet:i slot_id:i '
        'assembly_id:i mech_sep:r v_pos:r model:i method:i exact:i nst:i from:s '
        'type:s fringe:i kill_ent_fringe:l kill_exi_fringe:l dx:r dy:r ds:r dtheta:r '
        'dphi:r dpsi:r aper_tilt:r comments:s'),
    'ecollimator': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r tilt:r lrad:r magnet:i apertype:s '
        'aperture:R aper_offset:R aper_tol:R aper_vx:R aper_vy:R xsize:r ysize:r '
        'slot_id:i assembly_id:i mech_sep:r v_pos:r model:i method:i exact:i nst:i '
        'from:s type:s fringe:i kill_ent_fringe:l kill_exi_fringe:l dx:r dy:r ds:r '
        'dtheta:r dphi:r dpsi:r aper_tilt:r slice:i comments:s'),
    'rcollimator': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r tilt:r lrad:r magnet:i apertype:s '
        'aperture:R aper_offset:R aper_tol:R aper_vx:R aper_vy:R xsize:r ysize:r '
        'slot_id:i assembly_id:i mech_sep:r v_pos:r model:i method:i exact:i nst:i '
        'from:s type:s fringe:i kill_ent_fringe:l kill_exi_fringe:l dx:r dy:r ds:r '
        'dtheta:r dphi:r dpsi:r aper_tilt:r slice:i comments:s'),
    'beambeam': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r from:s type:s bbshape:i sigx:r '
        'sigy:r xma:r yma:r width:r magnet:i charge:r angle:r copx:r copy:r alfxs:r '
        'alfys:r dxs:r dys:r dpxs:r dpys:r sigts:r siges:r cot:r copt:r npart:r '
        'slice:i spacecharge:l apertype:s aperture:R aper_offset:R aper_tol:R '
        'aper_vx:R aper_vy:R cox:r coy:r slot_id:i assembly_id:i mech_sep:r v_pos:r '
        'bbdir:i bb_sc:l long_coup_off:l model:i method:i exact:i nst:i fringe:i '
        'kill_ent_fringe:l kill_exi_fringe:l dx:r dy:r ds:r dtheta:r dphi:r dpsi:r '
        'comments:s'),
    'instrument': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r tilt:r lrad:r apertype:s '
        'aperture:R aper_offset:R aper_tol:R aper_vx:R aper_vy:R slot_id:i '
        'assembly_id:i mech_sep:r v_pos:r magnet:i model:i method:i exact:i nst:i '
        'from:s type:s fringe:i kill_ent_fringe:l kill_exi_fringe:l dx:r dy:r ds:r '
        'dtheta:r dphi:r dpsi:r aper_tilt:r comments:s'),
    'marker': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r type:s apertype:s aperture:R '
        'aper_offset:R aper_tol:R aper_vx:R aper_vy:R slot_id:i assembly_id:i '
        'mech_sep:r v_pos:r magnet:i model:i method:i exact:i nst:i from:s fringe:i '
        'kill_ent_fringe:l kill_exi_fringe:l dx:r dy:r ds:r dtheta:r dphi:r dpsi:r '
        'aper_tilt:r comments:s'),
    'twcavity': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r volt:r lag:r freq:r harmon:i '
        'betrf:r pg:r shunt:r tfill:r eloss:r volterr:r lagerr:r nbin:i binmax:r '
        'magnet:i slice:i lfile:s tfile:s apertype:s aperture:R aper_offset:R '
        'aper_tol:R aper_vx:R aper_vy:R slot_id:i assembly_id:i mech_sep:r v_pos:r '
        'model:i method:i exact:i nst:i from:s type:s fringe:i kill_ent_fringe:l '
        'kill_exi_fringe:l dx:r dy:r ds:r dtheta:r dphi:r dpsi:r aper_tilt:r psi:r '
        'delta_lag:r comments:s'),
    'thinwire': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r apertype:s aperture:R '
        'aper_offset:R aper_tol:R aper_vx:R aper_vy:R magnet:i slot_id:i '
        'assembly_id:i mech_sep:r v_pos:r model:i method:i exact:i nst:i from:s '
        'type:s fringe:i kill_ent_fringe:l kill_exi_fringe:l dx:r dy:r ds:r dtheta:r '
        'dphi:r dpsi:r aper_tilt:r xma:R yma:R ilnorm:R comments:s'),
    'wire': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r apertype:s aperture:R '
        'aper_offset:R aper_tol:R aper_vx:R aper_vy:R magnet:i lrad:r slice:i '
        'slot_id:i assembly_id:i mech_sep:r v_pos:r model:i method:i exact:i nst:i '
        'from:s type:s fringe:i kill_ent_fringe:l kill_exi_fringe:l dx:r dy:r ds:r '
        'dtheta:r dphi:r dpsi:r aper_tilt:r xma:R yma:R current:R l_int:R l_phy:R '
        'closed_orbit:i comments:s'),
    'slmonitor': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r magnet:i apertype:s aperture:R '
        'aper_offset:R aper_tol:R aper_vx:R aper_vy:R slot_id:i assembly_id:i '
        'mech_sep:r v_pos:r model:i method:i exact:i nst:i from:s type:s fringe:i '
        'kill_ent_fringe:l kill_exi_fringe:l dx:r dy:r ds:r dtheta:r dphi:r dpsi:r '
        'aper_tilt:r comments:s'),
    'blmonitor': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r magnet:i apertype:s aperture:R '
        'aper_offset:R aper_tol:R aper_vx:R aper_vy:R slot_id:i assembly_id:i '
        'mech_sep:r v_pos:r model:i method:i exact:i nst:i from:s type:s fringe:i '
        'kill_ent_fringe:l kill_exi_fringe:l dx:r dy:r ds:r dtheta:r dphi:r dpsi:r '
        'aper_tilt:r comments:s'),
    'imonitor': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r magnet:i apertype:s aperture:R '
        'aper_offset:R aper_tol:R aper_vx:R aper_vy:R slot_id:i assembly_id:i '
        'mech_sep:r v_pos:r model:i method:i exact:i nst:i from:s type:s fringe:i '
        'kill_ent_fringe:l kill_exi_fringe:l dx:r dy:r ds:r dtheta:r dphi:r dpsi:r '
        'aper_tilt:r comments:s'),
    'dipedge': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r tilt:r e1:r h:r he:r hgap:r fint:r '
        'slice:i entrance:l apertype:s aperture:R aper_offset:R aper_tol:R aper_vx:R '
        'aper_vy:R slot_id:i assembly_id:i mech_sep:r v_pos:r magnet:i model:i '
        'method:i exact:i nst:i from:s type:s fringe:i kill_ent_fringe:l '
        'kill_exi_fringe:l dx:r dy:r ds:r dtheta:r dphi:r dpsi:r aper_tilt:r '
        'comments:s'),
    'changeref': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r magnet:i patch_ang:R patch_trans:R '
        'apertype:s aperture:R aper_offset:R aper_tol:R aper_vx:R aper_vy:R slot_id:i '
        'assembly_id:i mech_sep:r v_pos:r model:i method:i exact:i nst:i from:s '
        'type:s fringe:i kill_ent_fringe:l kill_exi_fringe:l dx:r dy:r ds:r dtheta:r '
        'dphi:r dpsi:r misexit:r aper_tilt:r comments:s'),
    'translation': (
        'at:r l:r kmax:r kmin:r calib:r dx:r dy:r ds:r exact:i comments:s'),
    'crabcavity': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r volt:r lag:r lagf:r freq:r '
        'harmon:i rv1:i rv2:i rv3:i rv4:i rph1:i rph2:i betrf:r pg:r shunt:r tfill:r '
        'eloss:r volterr:r lagerr:r nbin:i binmax:r magnet:i slice:i lfile:s tfile:s '
        'apertype:s aperture:R aper_offset:R aper_tol:R aper_vx:R aper_vy:R slot_id:i '
        'assembly_id:i mech_sep:r v_pos:r model:i method:i exact:i nst:i from:s '
        'type:s fringe:i kill_ent_fringe:l kill_exi_fringe:l no_cavity_totalpath:l '
        'dx:r dy:r ds:r dtheta:r dphi:r dpsi:r aper_tilt:r n_bessel:i tilt:r '
        'comments:s'),
    'placeholder': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r tilt:r lrad:r apertype:s '
        'aperture:R aper_offset:R aper_tol:R aper_vx:R aper_vy:R slot_id:i '
        'assembly_id:i mech_sep:r v_pos:r magnet:i model:i method:i exact:i nst:i '
        'from:s type:s fringe:i kill_ent_fringe:l kill_exi_fringe:l dx:r dy:r ds:r '
        'dtheta:r dphi:r dpsi:r aper_tilt:r comments:s'),
    'tkicker': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r tilt:r lrad:r hkick:r vkick:r '
        'chkick:r cvkick:r chflag:i cvflag:i slice:i apertype:s aperture:R '
        'aper_offset:R aper_tol:R aper_vx:R aper_vy:R magnet:i slot_id:i '
        'assembly_id:i mech_sep:r v_pos:r model:i method:i exact:i nst:i from:s '
        'type:s fringe:i frngmax:i kill_ent_fringe:l kill_exi_fringe:l dx:r dy:r ds:r '
        'dtheta:r dphi:r dpsi:r aper_tilt:r comments:s'),
    'hacdipole': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r from:s type:s volt:r lag:r freq:r '
        'harmon:i ramp1:i ramp2:i ramp3:i ramp4:i betrf:r pg:r magnet:i slice:i '
        'lfile:s tfile:s apertype:s aperture:R aper_offset:R aper_tol:R aper_vx:R '
        'aper_vy:R slot_id:i assembly_id:i mech_sep:r v_pos:r model:i method:i '
        'exact:i nst:i fringe:i frngmax:i kill_ent_fringe:l kill_exi_fringe:l dx:r '
        'dy:r ds:r dtheta:r dphi:r dpsi:r aper_tilt:r n_bessel:i comments:s'),
    'vacdipole': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r from:s type:s volt:r lag:r freq:r '
        'harmon:i ramp1:i ramp2:i ramp3:i ramp4:i betrf:r pg:r magnet:i slice:i '
        'lfile:s tfile:s apertype:s aperture:R aper_offset:R aper_tol:R aper_vx:R '
        'aper_vy:R slot_id:i assembly_id:i mech_sep:r v_pos:r model:i method:i '
        'exact:i nst:i fringe:i frngmax:i kill_ent_fringe:l kill_exi_fringe:l dx:r '
        'dy:r ds:r dtheta:r dphi:r dpsi:r aper_tilt:r n_bessel:i comments:s'),
    'nllens': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r knll:r cnll:r tilt:r lrad:r '
        'apertype:s aperture:R aper_offset:R aper_tol:R aper_vx:R aper_vy:R slot_id:i '
        'assembly_id:i mech_sep:r v_pos:r magnet:i model:i method:i exact:i nst:i '
        'from:s type:s fringe:i kill_ent_fringe:l kill_exi_fringe:l dx:r dy:r ds:r '
        'dtheta:r dphi:r dpsi:r aper_tilt:r comments:s'),
    'rfmultipole': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r noise:r noisemax:i npeak:R ntune:R '
        'nlag:R tilt:r lrad:r knl:R ksl:R apertype:s aperture:R aper_offset:R '
        'aper_tol:R aper_vx:R aper_vy:R slice:i slot_id:i assembly_id:i mech_sep:r '
        'v_pos:r magnet:i model:i method:i exact:i nst:i from:s type:s fringe:i '
        'kill_ent_fringe:l kill_exi_fringe:l dx:r dy:r ds:r dtheta:r dphi:r dpsi:r '
        'aper_tilt:r freq:r volt:r lag:r harmon:i pnl:R psl:R no_cavity_totalpath:l '
        'comments:s'),
    'collimator': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r tilt:r lrad:r magnet:i apertype:s '
        'aperture:R aper_offset:R aper_tol:R aper_vx:R aper_vy:R slot_id:i '
        'assembly_id:i mech_sep:r v_pos:r model:i method:i exact:i nst:i from:s '
        'type:s fringe:i kill_ent_fringe:l kill_exi_fringe:l dx:r dy:r ds:r dtheta:r '
        'dphi:r dpsi:r aper_tilt:r slice:i xma:R yma:R current:R l_int:R l_phy:R '
        'closed_orbit:i comments:s'),
    'changerefp0': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r tilt:r lrad:r magnet:i p0:r '
        'apertype:s aperture:R aper_offset:R aper_tol:R aper_vx:R aper_vy:R slot_id:i '
        'assembly_id:i mech_sep:r v_pos:r model:i method:i exact:i nst:i from:s '
        'type:s aper_tilt:r slice:i comments:s'),
    'sixmarker': (
        'at:r l:r kmax:r kmin:r calib:r polarity:r tilt:r lrad:r magnet:i f3string:s '
        'f3vector:R eltype:i attr:R apertype:s aperture:R aper_offset:R aper_tol:R '
        'aper_vx:R aper_vy:R slot_id:i assembly_id:i mech_sep:r v_pos:r model:i '
        'method:i exact:i nst:i from:s type:s aper_tilt:r comments:s'),
}

#: command -> its attributes
COMMANDS: dict[str, str] = {
    'aperture': (
        'file:s halofile:s range:s dqf:r betaqfx:r dp:r dparx:r dpary:r cor:r bbeat:r '
        'bbeat_x:r bbeat_y:r nco:i halo:R interval:r spec:r notsimple:l trueprofile:s '
        'offsetelem:s refnode:s'),
    'assign': (
        'echo:s truncate:l'),
    'beam': (
        'particle:s sequence:s bunched:l radiate:l mass:r charge:r energy:r pc:r '
        'gamma:r beta:r brho:r ex:r exn:r ey:r eyn:r et:r sigt:r sige:r kbunch:r '
        'npart:r bcurrent:r freq0:r circ:r dtbyds:r deltap:r alfa:r u0:r qs:r arad:r '
        'bv:r pdamp:R n1min:r'),
    'beta0': (
        'betx:r alfx:r mux:r bety:r alfy:r muy:r x:r px:r y:r py:r t:r pt:r dx:r '
        'dpx:r dy:r dpy:r wx:r phix:r dmux:r wy:r phiy:r dmuy:r ddx:r ddpx:r ddy:r '
        'ddpy:r r11:r r12:r r21:r r22:r energy:r'),
    'call': (
        'file:s'),
    'chdir': (
        'dir:s'),
    'coguess': (
        'x:r px:r y:r py:r t:r pt:r tolerance:r clear:l'),
    'create': (
        'table:s column:S'),
    'delete': (
        'sequence:s table:s'),
    'distribution': (
        'npart:i horizontal:s vertical:s longitudinal:s table:s cutsig_h:R cutsig_v:R '
        'betx:r bety:r alfx:r alfy:r use_intial:l cutsig_l:R'),
    'deselect': (
        'flag:s range:s class:s pattern:s clear:l'),
    'dumpsequ': (
        'sequence:s level:i file:s'),
    'exec': (
        ''),
    'exit': (
        ''),
    'extract': (
        'sequence:s newname:s refpos:s to:s from:s'),
    'fill': (
        'table:s row:i scale:r'),
    'shrink': (
        'table:s row:i'),
    'setvars': (
        'table:s row:i'),
    'help': (
        'dummy:s'),
    'option': (
        'echo:l echomacro:l echosystem:l info:l reset:l debug:l verbose:l rbarc:l '
        'rand:s randid:i synrad:i cfsbend:l thin_foc:l sympl:l tell:l threader:l '
        'trace:l verify:l no_fatal_stop:l twiss_print:l warn:l update_from_parent:l '
        'keep_exp_move:l thin_cf:l missing_file_fatal:l fdstep:r bborbit:l '
        'bb_ultra_relati:l bb_sxy_update:l emittance_update:l fast_error_func:l '
        'exit_loss_turn:l bucket_swap:l sc_setup:l sc_chrom_fix:l sc_3d_kick:l '
        'sc_3d_beamsize:l sc_3d_periodic:l sc_mult_ord:i sc_mytracksumm_maxlines:i '
        'sc_mytracksumm_per_turns:i sc_mytracksumm_start_particle:i '
        'sc_mytracksumm_end_particle:i sc_3d_kick_long:l'),
    'plot': (
        'vaxis:S vaxis1:S vaxis2:S vaxis3:S vaxis4:S haxis:s hmin:r hmax:r vmin:R '
        'vmax:R bars:i style:i colour:i symbol:i interpolate:l spline:l noline:l '
        'notitle:l noversion:l nolegend:l particle:S multiple:l ptc:l marker_plot:l '
        'range_plot:l zero_suppr:l table:s ptc_table:s title:s param:s range:s file:s '
        'trackfile:s'),
    'print': (
        'text:s'),
    'quit': (
        ''),
    'readtable': (
        'table:s file:s'),
    'readmytable': (
        'table:s file:s'),
    'removefile': (
        'file:s'),
    'renamefile': (
        'file:s to:s'),
    'copyfile': (
        'file:s to:s append:l'),
    'resbeam': (
        'sequence:s'),
    'resplot': (
        ''),
    'return': (
        ''),
    'save': (
        'sequence:S bare:l beam:l mad8:l noexpr:l csave:l file:s newname:s'),
    'save_state': (
        'sequence:S beam:l full:l csave:l file:s folder:s'),
    'savebeta': (
        'label:s place:s sequence:s clear:l'),
    'select': (
        'flag:s range:s class:s pattern:s slice:i step:r at:R thick:l column:S '
        'sequence:s full:l clear:l'),
    'set': (
        'sequence:s format:S'),
    'setplot': (
        'font:i lwidth:r xsize:r ysize:r ascale:r lscale:r sscale:r rscale:r post:i '
        'interpolate:l'),
    'sodd': (
        'detune:l distort1:l distort2:l start_stop:R noprint:l nosixtrack:l '
        'print_at_end:l print_all:l multipole_order_range:I'),
    'show': (
        ''),
    'stop': (
        ''),
    'system': (
        'dummy:s'),
    'title': (
        'dummy:s'),
    'threader': (
        'vector:R'),
    'use': (
        'period:s sequence:s range:s survey:l survtest:l'),
    'value': (
        'dummy:s'),
    'printf': (
        'text:s value:R'),
    'write': (
        'table:s file:s'),
    'sixtrack': (
        'mult_auto_off:l cavall:l markall:l aperture:l split:l mangle:l long_names:l '
        'multicol:l max_mult_ord:i six_version:i radius:r'),
    'ptc_create_universe': (
        'sector_nmul_max:i sector_nmul:i symprint:l ntpsa:l'),
    'ptc_export_xml': (
        'file:s'),
    'ptc_create_layout': (
        'time:l model:i method:i exact:l closed_layout:l nst:i mad_mult:l mad8:l '
        'offset_deltap:r errors_out:l magnet_name:s resplit:l thin:r xbend:r even:l'),
    'ptc_read_errors': (
        'overwrite:l'),
    'ptc_refresh_k': (
        'overwrite:l'),
    'ptc_move_to_layout': (
        'index:i'),
    'ptc_align': (
        ''),
    'ptc_select': (
        'table:s column:s polynomial:i monomial:s parametric:l quantity:S'),
    'ptc_select_moment': (
        'table:s column:s parametric:l moment_s:S moment:I quantity:S'),
    'ptc_knob': (
        'initial:s element:s kn:I ks:I exactmatch:l'),
    'ptc_putbeambeam': (
        'element:s local_s:r global_s:r xma:r yma:r sigx:r sigy:r'),
    'ptc_varyknob': (
        'initial:s element:s kn:i ks:i exactmatch:l trustrange:r step:r lower:r '
        'upper:r'),
    'ptc_setknobvalue': (
        'element:s kn:i ks:i refreshtables:l value:r'),
    'ptc_refreshpartables': (
        'refreshtables:l'),
    'rviewer': (
        'exactmatch:l'),
    'ptc_printparametric': (
        'filename:s format:s'),
    'ptc_setfieldcomp': (
        'fromerrtable:s add:l element:s kn:i ks:i value:r'),
    'ptc_eplacement': (
        'range:s x:r y:r z:r phi:r psi:r theta:r surveyall:l onlyposition:l '
        'onlyorientation:l autoplacedownstream:l refframe:s'),
    'ptc_printframes': (
        'file:s with:s format:s'),
    'ptc_twiss': (
        'betx:r alfx:r mux:r bety:r alfy:r muy:r x:r px:r y:r py:r t:r pt:r dx:r '
        'dpx:r dy:r dpy:r wx:r phix:r dmux:r wy:r phiy:r dmuy:r ddx:r ddpx:r ddy:r '
        'ddpy:r r11:r r12:r r21:r r22:r energy:r file:s table:s summary_file:s '
        'summary_table:s savemaps:l writetmap:l slice_magnets:l center_magnets:l '
        'deltap_dependency:l xdistr:s ydistr:s zdistr:s deltapreadsize:r '
        'bunchlegngth:r initial_moments_manual:l deltap:r range:s icase:i no:i '
        'closed_orbit:l rmatrix:l ring_parameters:l normal:l trackrdts:l '
        'initial_matrix_table:l initial_matrix_manual:l initial_map_manual:l '
        'ignore_map_orbit:l initial_ascript_manual:l re11:r re12:r re13:r re14:r '
        're15:r re16:r re21:r re22:r re23:r re24:r re25:r re26:r re31:r re32:r re33:r '
        're34:r re35:r re36:r re41:r re42:r re43:r re44:r re45:r re46:r re51:r re52:r '
        're53:r re54:r re55:r re56:r re61:r re62:r re63:r re64:r re65:r re66:r betz:r '
        'alfz:r muz:r maptable:l scale_with_pt:l beta0:s'),
    'ptc_moments': (
        'no:i xdistr:s ydistr:s zdistr:s'),
    'select_ptc_normal': (
        'dx:S dpx:S dy:S dpy:S q1:S dq1:S q2:S dq2:S gnfu:S haml:S anhx:S anhy:S '
        'eign:S clear:l'),
    'ptc_normal': (
        'icase:i no:i normal:l closed_orbit:l maptable:l time:l deltap:r x:r px:r y:r '
        'py:r t:r pt:r'),
    'ptc_trackline': (
        'turns:i ffile:i file:s gcs:l everystep:l tableallsteps:l extension:s '
        'rootntuple:l onetable:l'),
    'ptc_dumpmaps': (
        'range:s frombegin:s file:s'),
    'ptc_oneturnmap': (
        'x:r px:r y:r py:r t:r pt:r range:s file:s'),
    'ptc_track_shape': (
        'debug:i'),
    'ptc_setswitch': (
        'debuglevel:i mapdump:i madprint:l seed:i maxacceleration:l exact_mis:l '
        'totalpath:l spin:l radiation:l modulation:l stochastic:l envelope:l fringe:l '
        'nocavity:l nocharge:l time:l'),
    'ptc_enforce6d': (
        'flag:l'),
    'ptc_track': (
        'icase:i turns:i closed_orbit:l deltap:r time:l element_by_element:l '
        'radiation:l radiation_model1:l radiation_energy_loss:l radiation_quad:l '
        'space_charge:l beam_envelope:l dump:l onetable:l recloss:l file:s '
        'extension:s ffile:i rootntuple:l maxaper:R x:r px:r y:r py:r t:r pt:r '
        'norm_out:l norm_no:i'),
    'ptc_start': (
        'x:r px:r y:r py:r t:r pt:r fx:r phix:r fy:r phiy:r ft:r phit:r'),
    'ptc_observe': (
        'place:s'),
    'ptc_track_end': (
        ''),
    'ptc_script': (
        'file:s'),
    'ptc_open_gino': (
        'command:s'),
    'ptc_end': (
        ''),
    'correct': (
        'error:r ncorr:i monerror:i monscale:i monon:r moncut:r corrlim:r resout:i '
        'sequence:S clist:s mlist:s plane:s flag:s mode:s cond:i twissum:i orbit:s '
        'model:s corzero:i tworing:l beam1tab:s beam2tab:s target:s name_col:s '
        'x_col:s y_col:s units:r sngcut:r sngval:r extern:l'),
    'getorbit': (
        'file:s'),
    'readcorr': (
        'file:s'),
    'setcorr': (
        'table:s file:s'),
    'putorbit': (
        'file:s'),
    'getkick': (
        'file:s plane:s add:l direct:l'),
    'putkick': (
        'file:s plane:s direct:l'),
    'getdisp': (
        'file:s'),
    'putdisp': (
        'file:s'),
    'usekick': (
        'sequence:s status:s range:s class:s pattern:s'),
    'usemonitor': (
        'sequence:s status:s range:s class:s pattern:s'),
    'coption': (
        'seed:i print:i'),
    'seqedit': (
        'sequence:s'),
    'flatten': (
        ''),
    'install': (
        'element:s class:s at:r from:s last:l'),
    'move': (
        'element:s by:r to:r from:s last:l'),
    'remove': (
        'element:s'),
    'cycle': (
        'start:s'),
    'reflect': (
        ''),
    'replace': (
        'element:s by:s'),
    'endedit': (
        ''),
    'emit': (
        'deltap:r tol:r'),
    'taper': (
        'iterate:i stepsize:r reset:l file:s'),
    'ealign': (
        'dx:r dy:r ds:r dphi:r dtheta:r dpsi:r mrex:r mrey:r mredx:r mredy:r arex:r '
        'arey:r mscalx:r mscaly:r'),
    'eoption': (
        'seed:i add:l'),
    'eprint': (
        'full:l'),
    'esave': (
        'file:s full:l'),
    'etable': (
        'table:s'),
    'seterr': (
        'table:s file:s'),
    'efcomp': (
        'order:i hyster:i radius:r hcoeffn:R hcoeffs:R dkn:R dks:R dknr:R dksr:R '
        'rfm_freq:r rfm_harmon:i rfm_lag:r dpn:R dps:R'),
    'sddsin': (
        'table:s file:s'),
    'sddsout': (
        'table:s file:s'),
    'ibs': (
        'tolerance:r file:s steps:i'),
    'touschek': (
        'tolerance:r file:s'),
    'makethin': (
        'style:s sequence:s makedipedge:l makeconsistent:l minimizeparents:l '
        'makeendmarkers:l moreexpressions:i'),
    'survey': (
        'x0:r y0:r z0:r theta0:r phi0:r psi0:r file:s table:s perm_align_survey:l '
        'sequence:s'),
    'twiss': (
        'betx:r alfx:r mux:r bety:r alfy:r muy:r x:r px:r y:r py:r t:r pt:r dx:r '
        'dpx:r dy:r dpy:r wx:r phix:r dmux:r wy:r phiy:r dmuy:r ddx:r ddpx:r ddy:r '
        'ddpy:r r11:r r12:r r21:r r22:r energy:r chrom:l file:s save:s table:s '
        'beta0:s re11:r re12:r re13:r re14:r re15:r re16:r re21:r re22:r re23:r '
        're24:r re25:r re26:r re31:r re32:r re33:r re34:r re35:r re36:r re41:r re42:r '
        're43:r re44:r re45:r re46:r re51:r re52:r re53:r re54:r re55:r re56:r re61:r '
        're62:r re63:r re64:r re65:r re66:r centre:l ripken:l sectormap:l sectoracc:l '
        'sectorpure:l sectortable:s sectorfile:s rmatrix:l sequence:s line:s range:s '
        'useorbit:s keeporbit:s tolerance:r deltap:s exact:l eigenvector:l '
        'eigenfile:s tapering:l clorb_tol:r tap_itter:i notable:l'),
    'match': (
        'use_macro:l use_ptcknob:l betx:R alfx:R mux:R bety:R alfy:R muy:R x:R px:R '
        'y:R py:R t:R pt:R dx:R dpx:R dy:R dpy:R wx:R phix:R dmux:R wy:R phiy:R '
        'dmuy:R ddx:R ddpx:R ddy:R ddpy:R r11:R r12:R r21:R r22:R energy:R mvar1:R '
        'mvar2:R mvar3:R mvar4:R sequence:S beta0:S rmatrix:l chrom:l range:S '
        'deltap:R useorbit:S keeporbit:S vlength:l tapering:l slow:l orbit:l'),
    'endmatch': (
        'knobfile:s increment:s'),
    'migrad': (
        'tolerance:r calls:i strategy:i'),
    'simplex': (
        'tolerance:r calls:i'),
    'siman': (
        'tolerance:r calls:i'),
    'constraint': (
        'expr:s name:s weight:r range:s iindex:r class:s pattern:s betx:c alfx:c '
        'mux:c bety:c alfy:c muy:c x:c px:c y:c py:c t:c pt:c dx:c dpx:c dy:c dpy:c '
        'wx:c phix:c dmux:c wy:c phiy:c dmuy:c ddx:c ddpx:c ddy:c ddpy:c r11:c r12:c '
        'r21:c r22:c energy:c mvar1:c mvar2:c mvar3:c mvar4:c re11:c re12:c re13:c '
        're14:c re15:c re16:c re21:c re22:c re23:c re24:c re25:c re26:c re31:c re32:c '
        're33:c re34:c re35:c re36:c re41:c re42:c re43:c re44:c re45:c re46:c re51:c '
        're52:c re53:c re54:c re55:c re56:c re61:c re62:c re63:c re64:c re65:c re66:c '
        'sig11:c sig12:c sig13:c sig14:c sig15:c sig16:c sig21:c sig22:c sig23:c '
        'sig24:c sig25:c sig26:c sig31:c sig32:c sig33:c sig34:c sig35:c sig36:c '
        'sig41:c sig42:c sig43:c sig44:c sig45:c sig46:c sig51:c sig52:c sig53:c '
        'sig54:c sig55:c sig56:c sig61:c sig62:c sig63:c sig64:c sig65:c sig66:c '
        'alfa:c beta11:c alfa11:c mu1:c beta22:c alfa22:c mu2:c beta33:c alfa33:c '
        'mu3:c disp1:c disp2:c disp3:c disp4:c beta0:s sequence:s'),
    'couple': (
        'range:s mux:r muy:r'),
    'fix': (
        'name:s'),
    'level': (
        'level:i'),
    'vary': (
        'name:s step:r slope:i init:r knob:s lower:r opt:r upper:r'),
    'weight': (
        'betx:r alfx:r mux:r bety:r alfy:r muy:r x:r px:r y:r py:r t:r pt:r dx:r '
        'dpx:r dy:r dpy:r wx:r phix:r dmux:r wy:r phiy:r dmuy:r ddx:r ddpx:r ddy:r '
        'ddpy:r mvar1:r mvar2:r mvar3:r mvar4:r r11:r r12:r r21:r r22:r energy:r '
        'circ:r i1:r i2:r i3:r i4:r i5:r i5i2:r i5i1:r re11:r re12:r re13:r re14:r '
        're15:r re16:r re21:r re22:r re23:r re24:r re25:r re26:r re31:r re32:r re33:r '
        're34:r re35:r re36:r re41:r re42:r re43:r re44:r re45:r re46:r re51:r re52:r '
        're53:r re54:r re55:r re56:r re61:r re62:r re63:r re64:r re65:r re66:r '
        'sig11:r sig12:r sig13:r sig14:r sig15:r sig16:r sig21:r sig22:r sig23:r '
        'sig24:r sig25:r sig26:r sig31:r sig32:r sig33:r sig34:r sig35:r sig36:r '
        'sig41:r sig42:r sig43:r sig44:r sig45:r sig46:r sig51:r sig52:r sig53:r '
        'sig54:r sig55:r sig56:r sig61:r sig62:r sig63:r sig64:r sig65:r sig66:r '
        'alfa:r dumm:r'),
    'lmdif': (
        'tolerance:r calls:i'),
    'jacobian': (
        'tolerance:r calls:i cool:r balance:r random:r repeat:r bisec:i cond:r '
        'knobfile:s jacfile:s strategy:i'),
    'rmatrix': (
        'range:s rm:R weight:R'),
    'tmatrix': (
        'range:s tm:R weight:R'),
    'global': (
        'q1:c q2:c dq1:c dq2:c ddq1:c ddq2:c dq1de1:c dq1de2:c dq2de2:c gammatr:c '
        'dqmin:c dqmin_phase:c alfa:c sequence:s'),
    'gweight': (
        'q1:r q2:r dq1:r dq2:r ddq1:r ddq2:r dq1de1:r dq1de2:r dq2de2:r alfa:r '
        'dqmin:r dqmin_phase:r gammatr:r'),
    'sequence': (
        'at:r from:s refpos:s l:r add_pass:r next_sequ:s refer:s'),
    'endsequence': (
        ''),
    'sxfread': (
        'file:s'),
    'sxfwrite': (
        'file:s'),
    'track': (
        'deltap:r onepass:l update:l damp:l quantum:l seed:i dump:l aperture:l '
        'onetable:l recloss:l keeptrack:l file:s only_average:l extension:s'),
    'dynap': (
        'turns:i fastune:l lyapunov:r maxaper:R damp:l quantum:l orbit:l'),
    'endtrack': (
        ''),
    'run': (
        'maxaper:R turns:i ffile:i n_part_gain:r sigma_z:r deltap_rms:r deltap_max:r '
        'track_harmon:i alpha:r i_div_e_sum_max:r virgin_state:l checkpnt_restart:l'),
    'start': (
        'x:r px:r y:r py:r t:r pt:r fx:r phix:r fy:r phiy:r ft:r phit:r'),
    'ripple': (
        'variable:s amplitude:R frequency:R phase:R'),
    'observe': (
        'place:s'),
    'use_macro': (
        'name:s'),
    'setvars_lin': (
        'table:s row1:i row2:i param:s'),
    'add2expr': (
        'var:s expr:s'),
    'setvars_knob': (
        'table:s knob:s row:i noappend:l'),
    'setvars_const': (
        'table:s const:r'),
    'fill_knob': (
        'table:s knob:s scale:r row:i'),
}
