/* Checkpoints and restart (-checkpoint_, -grit_restart).
 *
 * A checkpoint is the complete state of a run in one HDF5 file,
 * <dir>/ckpt_<step>.h5: every migrated grain field and the transient fields
 * the next half kick reads (inverse inertial mass, plate-friction cap) in id
 * order (the id-order scatter of io.c), time, step, floor position, output and
 * monitor counters, the fluid state (GritFluidGetState: a list, so every fluid
 * solver adds its Vecs and counters in one place), the options string and a
 * fingerprint of the scene. It is written under a temporary name, synced and
 * renamed when complete; the newest -checkpoint_keep are kept.
 *
 * Restart equivalence. Contact forces are summed in the (cell, id) key order
 * of the last neighbour-list rebuild, and the pressure KSP carries a
 * preconditioner between solves. A restarted run rebuilds the lists and
 * creates its solvers afresh, so after writing a checkpoint the running
 * simulation does the same (RestartEquivalent): the restarted run then equals
 * the uninterrupted one bit for bit on the same number of ranks.
 *
 * Signals: SIGTERM/SIGINT set a flag (async-signal-safe); the time loop reads it
 * collectively every -checkpoint_check_every steps, writes a checkpoint and
 * stops with exit status 128 + signal. A second signal ends the process at once.
 * There is no random-number state: every random number is a hash of (seed, stream, id). */
#include "grit.h"
#include <petscviewerhdf5.h>
#include <signal.h>
#include <dirent.h>
#include <fcntl.h>
#include <unistd.h>
#include <errno.h>
#include <stdio.h>

#define GRIT_CHECKPOINT_FORMAT 1

static PetscLogEvent         CK_Write, CK_Read;
static volatile sig_atomic_t GritSignal = 0;

static void OnSignal(int sig)
{
  if (GritSignal) _exit(128 + sig); /* a second signal: stop now */
  GritSignal = sig;
}

/* names of the per-grain fields in the file, in enum order */
static const char *const GrRealNames[] = {"x", "y", "vx", "vy", "ax", "ay", "vpx", "vpy", "radius", "mass"};
static const char *const GrIntNames[]  = {"id", "layer", "tracer"};
_Static_assert(sizeof(GrRealNames) / sizeof(GrRealNames[0]) == GR_NREAL, "a name for every migrated real grain field");
_Static_assert(sizeof(GrIntNames) / sizeof(GrIntNames[0]) == GI_NINT, "a name for every migrated integer grain field");

PetscErrorCode GritCheckpointSetFromOptions(GritCheckpoint *ck, const GritOutput *out, MPI_Comm comm)
{
  PetscFunctionBeginUser;
  if (!CK_Write) {
    PetscCall(PetscLogEventRegister("GritCheckpoint", DM_CLASSID, &CK_Write));
    PetscCall(PetscLogEventRegister("GritRestart", DM_CLASSID, &CK_Read));
  }
  ck->every       = 0;
  ck->minutes     = 0;
  ck->keep        = 2;
  ck->check_every = 10;
  ck->on_signal   = PETSC_TRUE;
  ck->at_end      = PETSC_FALSE;
  ck->restart[0]  = 0;
  PetscCall(PetscSNPrintf(ck->dir, sizeof(ck->dir), "%s/checkpoints", out->dir));
  PetscOptionsBegin(comm, "checkpoint_", "Checkpoints and restart (also -grit_restart)", "grit");
  PetscCall(PetscOptionsInt("-every", "Steps between checkpoints; 0: off (steps)", "", ck->every, &ck->every, NULL));
  PetscCall(PetscOptionsReal("-minutes", "Wall-clock time between checkpoints; 0: off (min)", "", ck->minutes, &ck->minutes, NULL));
  PetscCall(PetscOptionsInt("-keep", "Number of newest checkpoints kept (-)", "", ck->keep, &ck->keep, NULL));
  PetscCall(PetscOptionsString("-dir", "Checkpoint directory (default: <-out_dir>/checkpoints)", "", ck->dir, ck->dir, sizeof(ck->dir), NULL));
  PetscCall(PetscOptionsInt("-check_every", "Steps between the collective checks of signals and the wall clock (steps)", "", ck->check_every, &ck->check_every, NULL));
  PetscCall(PetscOptionsBool("-on_signal", "On SIGTERM/SIGINT write a checkpoint and stop (exit status 128 + signal) (-)", "", ck->on_signal, &ck->on_signal, NULL));
  PetscCall(PetscOptionsBool("-at_end", "Also write a checkpoint when the run ends (-)", "", ck->at_end, &ck->at_end, NULL));
  PetscOptionsEnd();
  PetscOptionsBegin(comm, "grit_", "Restart", "grit");
  PetscCall(PetscOptionsString("-restart", "Continue from a checkpoint FILE, or the newest checkpoint in a DIR", "", ck->restart, ck->restart, sizeof(ck->restart), NULL));
  PetscOptionsEnd();
  /* hidden test option (docs/reliability.md): sleep inside the write of checkpoint number N, with the temporary file open */
  ck->test_sleep    = 0;
  ck->test_sleep_at = 1;
  PetscCall(PetscOptionsGetReal(NULL, NULL, "-checkpoint_test_sleep", &ck->test_sleep, NULL));
  PetscCall(PetscOptionsGetInt(NULL, NULL, "-checkpoint_test_sleep_at", &ck->test_sleep_at, NULL));
  PetscCheck(ck->every >= 0, comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -checkpoint_every = %" PetscInt_FMT " is out of range: allowed >= 0 steps (0: off)", ck->every);
  PetscCheck(ck->minutes >= 0, comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -checkpoint_minutes = %g is out of range: allowed >= 0 min (0: off)", (double)ck->minutes);
  PetscCheck(ck->keep >= 1, comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -checkpoint_keep = %" PetscInt_FMT " is out of range: allowed >= 1", ck->keep);
  PetscCheck(ck->check_every >= 1, comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -checkpoint_check_every = %" PetscInt_FMT " is out of range: allowed >= 1 steps", ck->check_every);
  PetscCheck(ck->test_sleep >= 0 && ck->test_sleep <= 600, comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -checkpoint_test_sleep = %g is out of range: allowed [0, 600] s", (double)ck->test_sleep);
  ck->restarted = PETSC_FALSE;
  ck->nwritten  = 0;
  ck->exit_code = 0;
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Bytes of one checkpoint (an estimate for the free-space check). */
static PetscLogDouble CheckpointBytes(GritSim sim)
{
  PetscLogDouble b = 16384 + 8.0 * (GR_NREAL + GI_NINT + 2) * sim->par.N;
  if (sim->fl.on) b += 8.0 * (GF_NF + 1) * sim->dom.Mx * sim->dom.My;
  return b;
}

/* Before any compute: the checkpoint directory is writable and has room for the
 * checkpoints kept; the signal handlers. */
PetscErrorCode GritCheckpointPrepare(GritSim sim)
{
  GritCheckpoint *ck = &sim->ck;
  int             ok = 1;
  PetscLogDouble  freeb = -1;
  PetscFunctionBeginUser;
  PetscCall(PetscTime(&ck->wall_last));
  if (ck->on_signal) {
    struct sigaction sa;
    memset(&sa, 0, sizeof(sa));
    sa.sa_handler = OnSignal;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = SA_RESTART;
    PetscCheck(!sigaction(SIGTERM, &sa, NULL) && !sigaction(SIGINT, &sa, NULL), PETSC_COMM_SELF, PETSC_ERR_SYS, "Cannot install the SIGTERM/SIGINT handlers: %s", strerror(errno));
  }
  /* periodic checkpoints: prove the directory now; a signal checkpoint alone creates it when needed */
  if (!(ck->every > 0 || ck->minutes > 0 || ck->at_end)) PetscFunctionReturn(PETSC_SUCCESS);
  if (!sim->dom.rank) {
    PetscErrorCode ierr;
    char           probe[PETSC_MAX_PATH_LEN];
    FILE          *f;
    PetscCall(PetscPushErrorHandler(PetscReturnErrorHandler, NULL));
    ierr = GritMkdirP(ck->dir);
    PetscCall(PetscPopErrorHandler());
    if (ierr) ok = 0;
    PetscCall(PetscSNPrintf(probe, sizeof(probe), "%s/.grit-write-probe", ck->dir));
    f = ok ? fopen(probe, "w") : NULL;
    if (!f || fputs("probe\n", f) < 0) ok = 0;
    if (f && fclose(f)) ok = 0;
    if (ok) remove(probe);
    if (ok) PetscCall(GritFreeBytes(ck->dir, &freeb));
  }
  PetscCallMPI(MPI_Bcast(&ok, 1, MPI_INT, 0, sim->comm));
  PetscCallMPI(MPI_Bcast(&freeb, 1, MPI_DOUBLE, 0, sim->comm));
  PetscCheck(ok, sim->comm, PETSC_ERR_FILE_OPEN, "Checkpoint directory %s (-checkpoint_dir) is not writable", ck->dir);
  {
    const PetscLogDouble need = CheckpointBytes(sim) * (ck->keep + 1);
    PetscCheck(freeb < 0 || freeb >= need, sim->comm, PETSC_ERR_FILE_WRITE, "Checkpoint directory %s has %.3g MB free, less than the %" PetscInt_FMT " + 1 checkpoints of %.3g MB that -checkpoint_keep needs", ck->dir, freeb / 1e6, ck->keep,
               CheckpointBytes(sim) / 1e6);
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* ---- the scene fingerprint: everything a restart must not change ---- */
typedef struct {
  const char *key;   /* attribute name */
  const char *label; /* what the user set */
  PetscReal   v;
} SceneItem;

static PetscInt Scene(GritSim sim, SceneItem *it)
{
  const GritParams *p  = &sim->par;
  const GritFluid  *fl = &sim->fl;
  PetscInt          n  = 0;
#define ADD(k, l, val) (it[n].key = "scene_" k, it[n].label = l, it[n].v = (PetscReal)(val), n++)
  ADD("grain_count", "-grain_count", p->N);
  ADD("cell_width", "-cell_width (m)", p->W);
  ADD("cell_height", "-cell_height (m)", p->H);
  ADD("cell_gap", "-cell_gap (m)", p->h);
  ADD("floor_velocity", "-cell_floor_velocity (m/s)", p->floor_v);
  ADD("grain_diameter", "-grain_diameter (m)", p->d);
  ADD("grain_spread", "-grain_spread", p->spread);
  ADD("grain_density", "-grain_density (kg/m^3)", p->rho_m);
  ADD("fluid_density", "-fluid_density (kg/m^3)", p->rho_f);
  ADD("restitution", "-grain_restitution", p->e);
  ADD("stiffness", "contact stiffness k (N/m; -grain_stiffness, -grain_max_overlap, -grain_impact_velocity)", p->k);
  ADD("gravity", "-grain_gravity (m/s^2)", p->g);
  ADD("time_step", "time step (s; -dem_dt, -dem_steps_per_contact)", sim->ct.dt);
  ADD("skin", "Verlet skin (m; -dem_skin)", sim->ct.skin);
  ADD("grid_x", "grid nodes in x (-grid_spacing, -da_grid_x)", sim->dom.Mx);
  ADD("grid_y", "grid nodes in y (-grid_spacing, -da_grid_y)", sim->dom.My);
  ADD("plate_friction", "-plate_friction", sim->pl.gamma);
  ADD("plate_janssen", "-plate_janssen", sim->pl.lambda);
  ADD("fluid_model", "-fluid_model (0 none, 1 darcy)", fl->on);
  if (fl->on) {
    ADD("fluid_viscosity", "-fluid_viscosity (Pa s)", fl->mu);
    ADD("fluid_carman_kozeny", "-fluid_carman_kozeny", fl->K_cc);
    ADD("fluid_rs_min", "-fluid_solid_fraction_min", fl->rs_min);
    ADD("fluid_rs_max", "-fluid_solid_fraction_max", fl->rs_max);
    ADD("fluid_f3d", "-fluid_factor_3d", fl->f3d);
    ADD("fluid_a_perm", "-fluid_permeability_radius (m)", fl->a_perm);
    ADD("fluid_pressure_force", "-fluid_pressure_force", fl->pressure_force);
    ADD("fluid_added_mass", "-fluid_added_mass", fl->added_mass);
    ADD("fluid_plate_drag", "-fluid_plate_drag", fl->plate_drag);
    ADD("fluid_solve_every", "-fluid_solve_every", fl->solve_every);
    ADD("fluid_tau_fraction", "-fluid_solve_tau_fraction", fl->tau_frac);
    ADD("fluid_bulk_modulus", "-fluid_bulk_modulus (Pa; inf: incompressible)", fl->K_T < PETSC_INFINITY ? fl->K_T : -1);
  }
#undef ADD
  return n;
}

/* ---- writing ---- */
static PetscErrorCode WriteIdVec(GritSim sim, PetscViewer v, const char *name, const PetscReal *c)
{
  Vec glob;
  PetscFunctionBeginUser;
  PetscCall(GritGrainsToIdOrder(sim, 1, c, NULL, &glob));
  PetscCall(PetscObjectSetName((PetscObject)glob, name));
  PetscCall(VecView(glob, v));
  PetscCall(VecDestroy(&glob));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* the Vec under a given dataset name, its own name kept */
static PetscErrorCode ViewNamed(Vec x, const char *name, PetscViewer v, PetscBool load)
{
  const char *cur;
  char        keep[256];
  PetscFunctionBeginUser;
  PetscCall(PetscObjectGetName((PetscObject)x, &cur));
  PetscCall(PetscStrncpy(keep, cur, sizeof(keep)));
  PetscCall(PetscObjectSetName((PetscObject)x, name));
  if (load) PetscCall(VecLoad(x, v));
  else PetscCall(VecView(x, v));
  PetscCall(PetscObjectSetName((PetscObject)x, keep));
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode WriteFile(GritSim sim, const char *tmp)
{
  GritGrains   *g = &sim->gr;
  PetscViewer   v;
  SceneItem     it[64];
  const PetscInt ns = Scene(sim, it), fmt = GRIT_CHECKPOINT_FORMAT, one = 1;
  PetscInt      nranks = sim->dom.size;
  PetscReal     maxov;
  char         *opts;
  PetscFunctionBeginUser;
  PetscCall(GritSimMaxOverlap(sim, &maxov)); /* a per-rank running maximum: store the global one */
  PetscCall(PetscViewerHDF5Open(sim->comm, tmp, FILE_MODE_WRITE, &v));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "grit_version", PETSC_STRING, GRIT_VERSION_STRING));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "checkpoint_format", PETSC_INT, &fmt));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "time", PETSC_REAL, &sim->t));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "step", PETSC_INT, &sim->step));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "nranks", PETSC_INT, &nranks));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "n_grains", PETSC_INT, &sim->par.N));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "floor_y", PETSC_REAL, &sim->par.floor_y));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "max_overlap", PETSC_REAL, &maxov));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "list_builds", PETSC_INT, &sim->ct.nbuilds));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "output_count", PETSC_INT, &sim->out.count));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "output_next_time", PETSC_REAL, &sim->out.next_t));
  for (PetscInt k = 0; k < ns; k++) PetscCall(PetscViewerHDF5WriteAttribute(v, "/", it[k].key, PETSC_REAL, &it[k].v));
  PetscCall(PetscOptionsGetAll(NULL, &opts));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "options", PETSC_STRING, opts));
  PetscCall(PetscFree(opts));
  PetscCall(PetscViewerHDF5PushGroup(v, "/grains"));
  for (PetscInt f = 0; f < GR_NREAL; f++) PetscCall(WriteIdVec(sim, v, GrRealNames[f], g->re[f]));
  {
    PetscReal *r;
    PetscCall(PetscMalloc1(g->nown + 1, &r));
    for (PetscInt f = 0; f < GI_NINT; f++) {
      for (PetscInt i = 0; i < g->nown; i++) r[i] = (PetscReal)g->in[f][i];
      PetscCall(WriteIdVec(sim, v, GrIntNames[f], r));
    }
    PetscCall(PetscFree(r));
  }
  /* transient fields read by the next half kick (set by the last force evaluation) */
  PetscCall(WriteIdVec(sim, v, "inverse_inertial_mass", g->minv));
  PetscCall(WriteIdVec(sim, v, "friction_cap", g->fcap));
  PetscCall(PetscViewerHDF5PopGroup(v));
  if (sim->ck.test_sleep > 0 && sim->ck.nwritten + 1 == sim->ck.test_sleep_at) {
    PetscCall(PetscPrintf(sim->comm, "grit: test: sleeping %g s inside the write of %s\n", (double)sim->ck.test_sleep, tmp));
    PetscCall(PetscSleep(sim->ck.test_sleep));
  }
  if (sim->fl.on) {
    GritStateList st;
    PetscCall(GritFluidGetState(&sim->fl, &st));
    PetscCall(PetscViewerHDF5PushGroup(v, "/fluid"));
    for (PetscInt k = 0; k < st.nvec; k++) PetscCall(ViewNamed(st.vec[k], st.vname[k], v, PETSC_FALSE));
    PetscCall(PetscViewerHDF5PopGroup(v));
    for (PetscInt k = 0; k < st.nint; k++) PetscCall(PetscViewerHDF5WriteAttribute(v, "/fluid", st.iname[k], PETSC_INT, st.ival[k]));
    for (PetscInt k = 0; k < st.nreal; k++) PetscCall(PetscViewerHDF5WriteAttribute(v, "/fluid", st.rname[k], PETSC_REAL, st.rval[k]));
  }
  if (sim->out.count > 0) { /* times of the snapshots so far, for the XDMF index */
    Vec          tv;
    PetscScalar *a;
    PetscCall(VecCreateMPI(sim->comm, sim->dom.rank ? 0 : sim->out.count, sim->out.count, &tv));
    PetscCall(VecGetArray(tv, &a));
    if (!sim->dom.rank)
      for (PetscInt k = 0; k < sim->out.count; k++) a[k] = sim->out.times[k];
    PetscCall(VecRestoreArray(tv, &a));
    PetscCall(PetscObjectSetName((PetscObject)tv, "output_times"));
    PetscCall(PetscViewerHDF5PushGroup(v, "/"));
    PetscCall(VecView(tv, v));
    PetscCall(PetscViewerHDF5PopGroup(v));
    PetscCall(VecDestroy(&tv));
  }
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "checkpoint_complete", PETSC_INT, &one));
  PetscCall(PetscViewerDestroy(&v));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* step number of a file name ckpt_<step>.h5, -1 if the name is not one */
static long CheckpointStep(const char *name)
{
  long step;
  int  len = 0;
  if (sscanf(name, "ckpt_%ld.h5%n", &step, &len) == 1 && len > 0 && name[len] == 0 && !strncmp(name + len - 3, ".h5", 3)) return step;
  return -1;
}

/* rank 0: steps of the complete checkpoints in dir, ascending */
static PetscErrorCode ListCheckpoints(const char *dir, PetscInt *n, long **steps)
{
  DIR           *d = opendir(dir);
  struct dirent *e;
  PetscInt       cap = 16;
  PetscFunctionBeginUser;
  *n = 0;
  PetscCall(PetscMalloc1(cap, steps));
  if (!d) PetscFunctionReturn(PETSC_SUCCESS);
  while ((e = readdir(d))) {
    const long s = CheckpointStep(e->d_name);
    if (s < 0) continue;
    if (*n == cap) {
      long *b;
      PetscCall(PetscMalloc1(2 * cap, &b));
      PetscCall(PetscArraycpy(b, *steps, cap));
      PetscCall(PetscFree(*steps));
      *steps = b;
      cap *= 2;
    }
    (*steps)[(*n)++] = s;
  }
  closedir(d);
  for (PetscInt a = 1; a < *n; a++) /* insertion sort */
    for (PetscInt b = a; b > 0 && (*steps)[b - 1] > (*steps)[b]; b--) {
      const long t = (*steps)[b];
      (*steps)[b] = (*steps)[b - 1];
      (*steps)[b - 1] = t;
    }
  PetscFunctionReturn(PETSC_SUCCESS);
}

static void SyncPath(const char *path)
{
  const int fd = open(path, O_RDONLY);
  if (fd >= 0) {
    (void)fsync(fd);
    close(fd);
  }
}

/* Write a checkpoint of the current state (collective). The file appears under its
 * final name only when complete; the newest -checkpoint_keep are kept. */
PetscErrorCode GritCheckpointWrite(GritSim sim, const char *reason)
{
  GritCheckpoint *ck = &sim->ck;
  char            path[PETSC_MAX_PATH_LEN], tmp[PETSC_MAX_PATH_LEN + 8];
  PetscErrorCode  ierr;
  PetscLogDouble  t0, t1;
  GritErrRecord   rec;
  int             ok = 1;
  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(CK_Write, 0, 0, 0, 0));
  PetscCall(PetscTime(&t0));
  PetscCall(PetscSNPrintf(path, sizeof(path), "%s/ckpt_%09" PetscInt_FMT ".h5", ck->dir, sim->step));
  PetscCall(PetscSNPrintf(tmp, sizeof(tmp), "%s.tmp", path));
  PetscCall(GritErrRecordInit(&rec));
  PetscCall(PetscPushErrorHandler(GritRecordErrorHandler, &rec));
  ierr = sim->dom.rank ? 0 : GritMkdirP(ck->dir);
  PetscCallMPI(MPI_Bcast(&ierr, 1, MPI_INT, 0, sim->comm));
  if (!ierr) ierr = WriteFile(sim, tmp);
  PetscCall(PetscPopErrorHandler());
  if (ierr) {
    PetscLogDouble freeb = -1;
    if (!sim->dom.rank) {
      remove(tmp);
      PetscCall(GritFreeBytes(ck->dir, &freeb));
    }
    SETERRQ(sim->comm, PETSC_ERR_FILE_WRITE, "Could not write checkpoint %s (%s; %.3g MB free in %s); the previous checkpoints are intact: %s", path, reason, freeb / 1e6, ck->dir, rec.msg[0] ? rec.msg : "(no message)");
  }
  if (!sim->dom.rank) {
    char d[PETSC_MAX_PATH_LEN];
    SyncPath(tmp);
    if (rename(tmp, path)) ok = 0;
    PetscCall(PetscSNPrintf(d, sizeof(d), "%s/.", ck->dir));
    SyncPath(d);
  }
  PetscCallMPI(MPI_Bcast(&ok, 1, MPI_INT, 0, sim->comm));
  PetscCheck(ok, sim->comm, PETSC_ERR_FILE_WRITE, "Could not rename %s to %s", tmp, path);
  ck->nwritten++;
  if (!sim->dom.rank) { /* keep the newest ck->keep */
    PetscInt n;
    long    *steps;
    PetscCall(ListCheckpoints(ck->dir, &n, &steps));
    for (PetscInt k = 0; k + ck->keep < n; k++) {
      char old[PETSC_MAX_PATH_LEN];
      PetscCall(PetscSNPrintf(old, sizeof(old), "%s/ckpt_%09ld.h5", ck->dir, steps[k]));
      remove(old);
    }
    PetscCall(PetscFree(steps));
  }
  PetscCallMPI(MPI_Barrier(sim->comm));
  PetscCall(PetscTime(&t1));
  PetscCall(PetscLogEventEnd(CK_Write, 0, 0, 0, 0));
  PetscCall(PetscPrintf(sim->comm, "grit: checkpoint %s (%s) at step %" PetscInt_FMT ", t = %.9g s, in %.3f s\n", path, reason, sim->step, (double)sim->t, (double)(t1 - t0)));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Neighbour lists rebuilt and fluid solver history dropped, as a restarted run
 * starts: the transient fields the next half kick reads (1/m_inertial, friction
 * cap) travel with their grains through the rebuild. tr: id-ordered values of
 * those two to use instead (restart), or NULL (take them from the grains). */
static PetscErrorCode RestartEquivalent(GritSim sim, Vec tr[2])
{
  GritGrains *g = &sim->gr;
  Vec         own[2] = {NULL, NULL};
  PetscFunctionBeginUser;
  if (!tr) {
    PetscCall(GritGrainsToIdOrder(sim, 1, g->minv, NULL, &own[0]));
    PetscCall(GritGrainsToIdOrder(sim, 1, g->fcap, NULL, &own[1]));
    tr = own;
  }
  PetscCall(GritSimRebuild(sim));
  PetscCall(GritGrainsFromIdOrder(sim, tr[0], 1, g->minv, NULL));
  PetscCall(GritGrainsFromIdOrder(sim, tr[1], 1, g->fcap, NULL));
  PetscCall(VecDestroy(&own[0]));
  PetscCall(VecDestroy(&own[1]));
  if (sim->fl.on) PetscCall(GritFluidResetHistory(&sim->fl));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* In the time loop, after output and monitor: checkpoints due by steps or wall
 * clock, and signals. *stop: the run must end now (after a signal). */
PetscErrorCode GritCheckpointStep(GritSim sim, PetscBool *stop)
{
  GritCheckpoint *ck = &sim->ck;
  PetscBool       due;
  int             flags[2] = {0, 0};
  PetscFunctionBeginUser;
  *stop = PETSC_FALSE;
  due = (PetscBool)(ck->every > 0 && sim->step % ck->every == 0);
  if ((ck->on_signal || ck->minutes > 0) && sim->step % ck->check_every == 0) {
    PetscLogDouble now;
    PetscCall(PetscTime(&now));
    flags[0] = ck->on_signal ? (int)GritSignal : 0;
    flags[1] = ck->minutes > 0 && now - ck->wall_last >= 60 * ck->minutes;
    PetscCallMPI(MPI_Allreduce(MPI_IN_PLACE, flags, 2, MPI_INT, MPI_MAX, sim->comm));
  }
  if (flags[0]) {
    const char *name = flags[0] == SIGTERM ? "SIGTERM" : flags[0] == SIGINT ? "SIGINT" : "a signal";
    PetscCall(PetscPrintf(sim->comm, "grit: caught %s at step %" PetscInt_FMT ", t = %.9g s: writing a checkpoint and stopping\n", name, sim->step, (double)sim->t));
    PetscCall(GritCheckpointWrite(sim, name));
    PetscCall(PetscPrintf(sim->comm, "grit: stopped by %s; continue with -grit_restart %s\n", name, ck->dir));
    ck->exit_code = 128 + flags[0];
    *stop         = PETSC_TRUE;
    PetscFunctionReturn(PETSC_SUCCESS);
  }
  if (due || flags[1]) {
    PetscCall(GritCheckpointWrite(sim, due ? "every" : "wall clock"));
    PetscCall(PetscTime(&ck->wall_last));
    PetscCall(RestartEquivalent(sim, NULL));
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritCheckpointEnd(GritSim sim)
{
  PetscFunctionBeginUser;
  if (sim->ck.at_end && !sim->ck.exit_code) PetscCall(GritCheckpointWrite(sim, "end of run"));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* ---- restart ---- */

/* the file to restart from: FILE, or the newest complete checkpoint in DIR */
static PetscErrorCode ResolveRestart(GritSim sim, char *path, size_t len)
{
  PetscBool isdir;
  int       found = 1;
  PetscFunctionBeginUser;
  PetscCall(PetscTestDirectory(sim->ck.restart, 'r', &isdir));
  if (!isdir) {
    PetscCall(PetscStrncpy(path, sim->ck.restart, len));
    PetscFunctionReturn(PETSC_SUCCESS);
  }
  if (!sim->dom.rank) {
    PetscInt n;
    long    *steps;
    PetscCall(ListCheckpoints(sim->ck.restart, &n, &steps));
    if (n) PetscCall(PetscSNPrintf(path, len, "%s/ckpt_%09ld.h5", sim->ck.restart, steps[n - 1]));
    else found = 0;
    PetscCall(PetscFree(steps));
  }
  PetscCallMPI(MPI_Bcast(&found, 1, MPI_INT, 0, sim->comm));
  PetscCheck(found, sim->comm, PETSC_ERR_FILE_OPEN, "-grit_restart %s: the directory holds no complete checkpoint (ckpt_<step>.h5)", sim->ck.restart);
  PetscCallMPI(MPI_Bcast(path, (PetscMPIInt)len, MPI_CHAR, 0, sim->comm));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Refuse a checkpoint of another format, grit version or scene, naming every difference. */
static PetscErrorCode CheckCompatible(GritSim sim, PetscViewer v, const char *path)
{
  SceneItem      it[64];
  const PetscInt ns = Scene(sim, it);
  PetscInt       fmt = -1, complete = 0;
  PetscBool      has;
  char          *ver = NULL, msg[4096] = "";
  size_t         len = 0;
  PetscFunctionBeginUser;
  PetscCall(PetscViewerHDF5HasAttribute(v, "/", "checkpoint_format", &has));
  PetscCheck(has, sim->comm, PETSC_ERR_FILE_UNEXPECTED, "%s is not a grit checkpoint (no checkpoint_format attribute; snapshots restart with -init_type file)", path);
  PetscCall(PetscViewerHDF5ReadAttribute(v, "/", "checkpoint_format", PETSC_INT, NULL, &fmt));
  PetscCall(PetscViewerHDF5HasAttribute(v, "/", "checkpoint_complete", &has));
  if (has) PetscCall(PetscViewerHDF5ReadAttribute(v, "/", "checkpoint_complete", PETSC_INT, NULL, &complete));
  PetscCheck(complete == 1, sim->comm, PETSC_ERR_FILE_UNEXPECTED, "Checkpoint %s is incomplete (written by a run that stopped during the write)", path);
  PetscCheck(fmt == GRIT_CHECKPOINT_FORMAT, sim->comm, PETSC_ERR_FILE_UNEXPECTED, "Checkpoint %s has format %" PetscInt_FMT ", this grit reads format %d", path, fmt, GRIT_CHECKPOINT_FORMAT);
  PetscCall(PetscViewerHDF5ReadAttribute(v, "/", "grit_version", PETSC_STRING, NULL, &ver));
  PetscCall(PetscStrcmp(ver, GRIT_VERSION_STRING, &has));
  if (!has) {
    PetscCall(PetscSNPrintf(msg, sizeof(msg), "\n  grit version: %s in the checkpoint, %s now", ver, GRIT_VERSION_STRING));
    PetscCall(PetscStrlen(msg, &len));
  }
  PetscCall(PetscFree(ver));
  for (PetscInt k = 0; k < ns; k++) {
    PetscReal val = PETSC_MAX_REAL;
    PetscCall(PetscViewerHDF5HasAttribute(v, "/", it[k].key, &has));
    if (has) PetscCall(PetscViewerHDF5ReadAttribute(v, "/", it[k].key, PETSC_REAL, NULL, &val));
    if (val != it[k].v) {
      if (has) PetscCall(PetscSNPrintf(msg + len, sizeof(msg) - len, "\n  %s: %.17g in the checkpoint, %.17g now", it[k].label, (double)val, (double)it[k].v));
      else PetscCall(PetscSNPrintf(msg + len, sizeof(msg) - len, "\n  %s: absent from the checkpoint, %.17g now", it[k].label, (double)it[k].v));
      PetscCall(PetscStrlen(msg, &len));
    }
  }
  PetscCheck(!len, sim->comm, PETSC_ERR_ARG_INCOMP, "Checkpoint %s does not belong to this scene or grit version; it differs in:%s\n(a restart may change only the run length, output, monitor, checkpoint and solver options)", path, msg);
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* n values per grain in id order, this rank's contiguous share of the ids */
static PetscErrorCode LoadShare(GritSim sim, PetscViewer v, const char *name, PetscInt nloc, Vec *x)
{
  PetscFunctionBeginUser;
  PetscCall(VecCreate(sim->comm, x));
  PetscCall(VecSetSizes(*x, nloc, sim->par.N));
  PetscCall(VecSetType(*x, VECMPI));
  PetscCall(PetscObjectSetName((PetscObject)*x, name));
  PetscCall(VecLoad(*x, v));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritCheckpointRestart(GritSim sim)
{
  GritCheckpoint    *ck = &sim->ck;
  GritGrains        *g  = &sim->gr;
  PetscViewer        v;
  char               path[PETSC_MAX_PATH_LEN];
  const PetscInt     N = sim->par.N, size = sim->dom.size, rank = sim->dom.rank;
  const PetscInt     nloc = N / size + (rank < N % size ? 1 : 0);
  PetscInt           nranks = 0;
  Vec                x, tr[2];
  const PetscScalar *a;
  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(CK_Read, 0, 0, 0, 0));
  PetscCall(ResolveRestart(sim, path, sizeof(path)));
  {
    PetscBool ex;
    PetscCall(PetscTestFile(path, 'r', &ex));
    PetscCheck(ex, sim->comm, PETSC_ERR_FILE_OPEN, "Cannot read checkpoint %s (-grit_restart)", path);
  }
  PetscCall(PetscViewerHDF5Open(sim->comm, path, FILE_MODE_READ, &v));
  PetscCall(CheckCompatible(sim, v, path));
  PetscCall(PetscViewerHDF5ReadAttribute(v, "/", "time", PETSC_REAL, NULL, &sim->t));
  PetscCall(PetscViewerHDF5ReadAttribute(v, "/", "step", PETSC_INT, NULL, &sim->step));
  PetscCall(PetscViewerHDF5ReadAttribute(v, "/", "nranks", PETSC_INT, NULL, &nranks));
  PetscCall(PetscViewerHDF5ReadAttribute(v, "/", "floor_y", PETSC_REAL, NULL, &sim->par.floor_y));
  PetscCall(PetscViewerHDF5ReadAttribute(v, "/", "max_overlap", PETSC_REAL, NULL, &sim->ct.maxov));
  PetscCall(PetscViewerHDF5ReadAttribute(v, "/", "list_builds", PETSC_INT, NULL, &sim->ct.nbuilds));
  PetscCall(PetscViewerHDF5ReadAttribute(v, "/", "output_count", PETSC_INT, NULL, &sim->out.count));
  PetscCall(PetscViewerHDF5ReadAttribute(v, "/", "output_next_time", PETSC_REAL, NULL, &sim->out.next_t));
  /* grains: this rank's share of the ids, then each to the rank that owns its position */
  PetscCheck(g->nown == 0, sim->comm, PETSC_ERR_ORDER, "GritCheckpointRestart needs an empty grain store");
  PetscCall(GritGrainsReserve(g, nloc + 1));
  PetscCall(PetscViewerHDF5PushGroup(v, "/grains"));
  for (PetscInt f = 0; f < GR_NREAL + GI_NINT; f++) {
    PetscCall(LoadShare(sim, v, f < GR_NREAL ? GrRealNames[f] : GrIntNames[f - GR_NREAL], nloc, &x));
    PetscCall(VecGetArrayRead(x, &a));
    for (PetscInt i = 0; i < nloc; i++) {
      if (f < GR_NREAL) g->re[f][i] = PetscRealPart(a[i]);
      else g->in[f - GR_NREAL][i] = (PetscInt)PetscRealPart(a[i]);
    }
    PetscCall(VecRestoreArrayRead(x, &a));
    PetscCall(VecDestroy(&x));
  }
  PetscCall(LoadShare(sim, v, "inverse_inertial_mass", nloc, &tr[0]));
  PetscCall(LoadShare(sim, v, "friction_cap", nloc, &tr[1]));
  PetscCall(PetscViewerHDF5PopGroup(v));
  g->nown   = nloc;
  g->nghost = 0;
  PetscCall(GritDomainRedistribute(&sim->dom, g, N));
  PetscCall(GritSimCheckGrains(sim));
  /* fluid state */
  if (sim->fl.on) {
    GritStateList st;
    PetscCall(GritFluidGetState(&sim->fl, &st));
    PetscCall(PetscViewerHDF5PushGroup(v, "/fluid"));
    for (PetscInt k = 0; k < st.nvec; k++) PetscCall(ViewNamed(st.vec[k], st.vname[k], v, PETSC_TRUE));
    PetscCall(PetscViewerHDF5PopGroup(v));
    for (PetscInt k = 0; k < st.nint; k++) PetscCall(PetscViewerHDF5ReadAttribute(v, "/fluid", st.iname[k], PETSC_INT, NULL, st.ival[k]));
    for (PetscInt k = 0; k < st.nreal; k++) PetscCall(PetscViewerHDF5ReadAttribute(v, "/fluid", st.rname[k], PETSC_REAL, NULL, st.rval[k]));
  }
  /* snapshot times so far */
  if (sim->out.count > 0) {
    Vec tv;
    PetscCall(PetscFree(sim->out.times));
    sim->out.timescap = PetscMax(16, 2 * sim->out.count);
    PetscCall(PetscMalloc1(sim->out.timescap, &sim->out.times));
    PetscCall(VecCreateMPI(sim->comm, rank ? 0 : sim->out.count, sim->out.count, &tv));
    PetscCall(PetscObjectSetName((PetscObject)tv, "output_times"));
    PetscCall(PetscViewerHDF5PushGroup(v, "/"));
    PetscCall(VecLoad(tv, v));
    PetscCall(PetscViewerHDF5PopGroup(v));
    PetscCall(VecGetArrayRead(tv, &a));
    if (!rank)
      for (PetscInt k = 0; k < sim->out.count; k++) sim->out.times[k] = PetscRealPart(a[k]);
    PetscCall(VecRestoreArrayRead(tv, &a));
    PetscCallMPI(MPI_Bcast(sim->out.times, (PetscMPIInt)sim->out.count, MPIU_REAL, 0, sim->comm));
    PetscCall(VecDestroy(&tv));
  }
  PetscCall(PetscViewerDestroy(&v));
  /* lists, ghosts and fresh solvers, exactly as the run that wrote the checkpoint did after writing it */
  PetscCall(RestartEquivalent(sim, tr));
  PetscCall(VecDestroy(&tr[0]));
  PetscCall(VecDestroy(&tr[1]));
  ck->restarted = PETSC_TRUE;
  PetscCall(PetscLogEventEnd(CK_Read, 0, 0, 0, 0));
  PetscCall(PetscPrintf(sim->comm, "grit: restarted from %s at step %" PetscInt_FMT ", t = %.9g s (written on %" PetscInt_FMT " ranks, now %" PetscInt_FMT ")\n", path, sim->step, (double)sim->t, nranks, size));
  PetscFunctionReturn(PETSC_SUCCESS);
}
