/* HDF5 snapshots (-out_): grains sorted by permanent id through a VecScatter,
 * written collectively with PETSc's HDF5 viewer, so the file content does not
 * depend on the rank count. Every file is written under a temporary name and
 * renamed when complete; the XDMF index (snapshots.xmf) likewise. */
#include "grit.h"
#include <petscviewerhdf5.h>
#include <stdio.h>
#include <errno.h>
#include <sys/stat.h>
#include <sys/statvfs.h>

/* mkdir -p on the calling rank; fails with a message naming the directory. */
PetscErrorCode GritMkdirP(const char *dir)
{
  char buf[PETSC_MAX_PATH_LEN];
  PetscFunctionBeginUser;
  PetscCall(PetscStrncpy(buf, dir, sizeof(buf)));
  for (char *c = buf + 1; *c; c++) {
    if (*c != '/') continue;
    *c = 0;
    PetscCheck(!mkdir(buf, 0777) || errno == EEXIST, PETSC_COMM_SELF, PETSC_ERR_FILE_OPEN, "Cannot create directory %s: %s", buf, strerror(errno));
    *c = '/';
  }
  PetscCheck(!mkdir(buf, 0777) || errno == EEXIST, PETSC_COMM_SELF, PETSC_ERR_FILE_OPEN, "Cannot create directory %s: %s", buf, strerror(errno));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritFreeBytes(const char *dir, PetscLogDouble *bytes)
{
  struct statvfs s;
  PetscFunctionBeginUser;
  *bytes = statvfs(dir, &s) ? -1 : (PetscLogDouble)s.f_bavail * (PetscLogDouble)s.f_frsize;
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Bytes of one snapshot (an estimate: datasets plus attributes and the options string). */
static PetscLogDouble SnapshotBytes(GritSim sim)
{
  PetscLogDouble b = 16384 + sim->par.N * (5.0 * sizeof(PetscReal) + 3.0 * sizeof(PetscInt));
  if (sim->fl.on) b += 8.0 * sizeof(PetscReal) * sim->dom.Mx * sim->dom.My;
  return b;
}

PetscErrorCode GritOutputSetFromOptions(GritOutput *out, MPI_Comm comm)
{
  PetscFunctionBeginUser;
  PetscCall(PetscStrcpy(out->dir, "out"));
  out->interval = 0;
  out->every    = 0;
  PetscOptionsBegin(comm, "out_", "Output", "grit");
  PetscCall(PetscOptionsString("-dir", "Output directory (snapshots snap_NNNNN.h5 and snapshots.xmf)", "", out->dir, out->dir, sizeof(out->dir), NULL));
  PetscCall(PetscOptionsReal("-interval", "Snapshot interval in simulated time (s); 0: off", "", out->interval, &out->interval, NULL));
  PetscCall(PetscOptionsInt("-every", "Snapshot interval in steps; 0: off", "", out->every, &out->every, NULL));
  PetscOptionsEnd();
  PetscCheck(out->interval >= 0, comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -out_interval = %g is out of range: allowed >= 0 s", (double)out->interval);
  PetscCheck(out->every >= 0, comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -out_every = %" PetscInt_FMT " is out of range: allowed >= 0", out->every);
  out->enabled = (PetscBool)(out->interval > 0 || out->every > 0);
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Create the output directory and prove it writable before any computing. */
PetscErrorCode GritOutputPrepare(GritSim sim)
{
  GritOutput    *out   = &sim->out;
  int            ok    = 1;
  PetscLogDouble freeb = -1;
  PetscFunctionBeginUser;
  if (!out->enabled) PetscFunctionReturn(PETSC_SUCCESS);
  if (!sim->dom.rank) {
    char  probe[PETSC_MAX_PATH_LEN];
    FILE *f;
    {
      PetscErrorCode ierr;
      PetscCall(PetscPushErrorHandler(PetscReturnErrorHandler, NULL));
      ierr = GritMkdirP(out->dir);
      PetscCall(PetscPopErrorHandler());
      if (ierr) ok = 0;
    }
    PetscCall(PetscSNPrintf(probe, sizeof(probe), "%s/.grit-write-probe", out->dir));
    f = ok ? fopen(probe, "w") : NULL;
    if (!f || fputs("probe\n", f) < 0) ok = 0;
    if (f && fclose(f)) ok = 0;
    if (ok) remove(probe);
    if (ok) PetscCall(GritFreeBytes(out->dir, &freeb));
  }
  PetscCallMPI(MPI_Bcast(&ok, 1, MPI_INT, 0, sim->comm));
  PetscCallMPI(MPI_Bcast(&freeb, 1, MPI_DOUBLE, 0, sim->comm));
  PetscCheck(ok, sim->comm, PETSC_ERR_FILE_OPEN, "Output directory %s (-out_dir) is not writable", out->dir);
  { /* room for the snapshots of the whole run? refuse if not even one fits, warn if not all */
    const PetscLogDouble one = SnapshotBytes(sim);
    PetscLogDouble       n   = 1;
    if (out->interval > 0) n = PetscFloorReal(sim->t_final / out->interval) + 1;
    else if (out->every > 0) {
      PetscLogDouble steps = sim->t_final / sim->ct.dt;
      if (sim->max_steps >= 0) steps = PetscMin(steps, (PetscLogDouble)sim->max_steps);
      n = PetscFloorReal(steps / out->every) + 1;
    }
    PetscCheck(freeb < 0 || freeb >= one, sim->comm, PETSC_ERR_FILE_WRITE, "Output directory %s (-out_dir) has %.3g MB free, less than one snapshot (%.3g MB): free some space or choose another -out_dir", out->dir, freeb / 1e6, one / 1e6);
    if (freeb >= 0 && freeb < n * one) PetscCall(PetscPrintf(sim->comm, "grit: WARNING: output directory %s has %.3g MB free, the %.0f snapshots of this run need about %.3g MB\n", out->dir, freeb / 1e6, (double)n, n * one / 1e6));
  }
  out->next_t = 0;
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* The scatter between the owned grains (bs values each, owned order) and a global
 * Vec in id order (row k holds grain k whatever the decomposition); loc is the
 * owned-order sequential Vec. */
static PetscErrorCode IdScatter(GritSim sim, PetscInt bs, Vec glob, Vec *loc, VecScatter *sc)
{
  GritGrains *g = &sim->gr;
  IS          is;
  PetscFunctionBeginUser;
  PetscCall(VecCreateSeq(PETSC_COMM_SELF, bs * g->nown, loc));
  PetscCall(ISCreateBlock(PETSC_COMM_SELF, bs, g->nown, g->in[GI_ID], PETSC_COPY_VALUES, &is));
  PetscCall(VecScatterCreate(*loc, NULL, glob, is, sc));
  PetscCall(ISDestroy(&is));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* A per-grain quantity (bs = 1 or 2 components, owned order) scattered into a
 * global Vec in id order: row k holds grain k whatever the decomposition. */
PetscErrorCode GritGrainsToIdOrder(GritSim sim, PetscInt bs, const PetscReal *c0, const PetscReal *c1, Vec *glob)
{
  GritGrains  *g = &sim->gr;
  Vec          loc;
  VecScatter   sc;
  PetscScalar *a;
  PetscFunctionBeginUser;
  PetscCall(VecCreate(sim->comm, glob));
  PetscCall(VecSetSizes(*glob, PETSC_DECIDE, bs * sim->par.N));
  PetscCall(VecSetBlockSize(*glob, bs));
  PetscCall(VecSetType(*glob, VECMPI));
  PetscCall(IdScatter(sim, bs, *glob, &loc, &sc));
  PetscCall(VecGetArray(loc, &a));
  for (PetscInt i = 0; i < g->nown; i++) {
    a[bs * i] = c0[i];
    if (bs == 2) a[bs * i + 1] = c1[i];
  }
  PetscCall(VecRestoreArray(loc, &a));
  PetscCall(VecScatterBegin(sc, loc, *glob, INSERT_VALUES, SCATTER_FORWARD));
  PetscCall(VecScatterEnd(sc, loc, *glob, INSERT_VALUES, SCATTER_FORWARD));
  PetscCall(VecScatterDestroy(&sc));
  PetscCall(VecDestroy(&loc));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* The reverse: the owned grains take their rows of an id-ordered global Vec (bs*N entries). */
PetscErrorCode GritGrainsFromIdOrder(GritSim sim, Vec glob, PetscInt bs, PetscReal *c0, PetscReal *c1)
{
  GritGrains        *g = &sim->gr;
  Vec                loc;
  VecScatter         sc;
  const PetscScalar *a;
  PetscInt           n;
  PetscFunctionBeginUser;
  PetscCall(VecGetSize(glob, &n));
  PetscCheck(n == bs * sim->par.N, sim->comm, PETSC_ERR_ARG_SIZ, "Id-ordered vector of size %" PetscInt_FMT ", expected %" PetscInt_FMT, n, bs * sim->par.N);
  PetscCall(IdScatter(sim, bs, glob, &loc, &sc));
  PetscCall(VecScatterBegin(sc, glob, loc, INSERT_VALUES, SCATTER_REVERSE));
  PetscCall(VecScatterEnd(sc, glob, loc, INSERT_VALUES, SCATTER_REVERSE));
  PetscCall(VecGetArrayRead(loc, &a));
  for (PetscInt i = 0; i < g->nown; i++) {
    c0[i] = PetscRealPart(a[bs * i]);
    if (bs == 2) c1[i] = PetscRealPart(a[bs * i + 1]);
  }
  PetscCall(VecRestoreArrayRead(loc, &a));
  PetscCall(VecScatterDestroy(&sc));
  PetscCall(VecDestroy(&loc));
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode WriteReal(GritSim sim, PetscViewer v, const char *name, PetscInt bs, const PetscReal *c0, const PetscReal *c1)
{
  Vec glob;
  PetscFunctionBeginUser;
  PetscCall(GritGrainsToIdOrder(sim, bs, c0, c1, &glob));
  PetscCall(PetscObjectSetName((PetscObject)glob, name));
  PetscCall(VecView(glob, v));
  PetscCall(VecDestroy(&glob));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Integer tags are written as an IS (PETSc's integer datasets) in id order. */
static PetscErrorCode WriteInt(GritSim sim, PetscViewer v, const char *name, const PetscInt *c)
{
  GritGrains        *g = &sim->gr;
  Vec                glob;
  IS                 out;
  PetscReal         *r;
  const PetscScalar *b;
  PetscInt           n, *vals;
  PetscFunctionBeginUser;
  PetscCall(PetscMalloc1(g->nown + 1, &r));
  for (PetscInt i = 0; i < g->nown; i++) r[i] = (PetscReal)c[i];
  PetscCall(GritGrainsToIdOrder(sim, 1, r, NULL, &glob));
  PetscCall(PetscFree(r));
  PetscCall(VecGetLocalSize(glob, &n));
  PetscCall(PetscMalloc1(n, &vals));
  PetscCall(VecGetArrayRead(glob, &b));
  for (PetscInt i = 0; i < n; i++) vals[i] = (PetscInt)PetscRealPart(b[i]);
  PetscCall(VecRestoreArrayRead(glob, &b));
  PetscCall(ISCreateGeneral(sim->comm, n, vals, PETSC_OWN_POINTER, &out));
  PetscCall(PetscObjectSetName((PetscObject)out, name));
  PetscCall(ISView(out, v));
  PetscCall(ISDestroy(&out));
  PetscCall(VecDestroy(&glob));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Write one snapshot to path (through path.tmp). cache_key, if given, is stored as an attribute. */
PetscErrorCode GritOutputWriteSnapshot(GritSim sim, const char *path, const char *cache_key)
{
  GritGrains *g = &sim->gr;
  PetscViewer v;
  char        tmp[PETSC_MAX_PATH_LEN], *opts;
  PetscInt    nranks = sim->dom.size, step = sim->step, N = sim->par.N;
  PetscReal   t = sim->t;
  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(GritLog.write, 0, 0, 0, 0));
  PetscCall(PetscSNPrintf(tmp, sizeof(tmp), "%s.tmp", path));
  PetscCall(PetscViewerHDF5Open(sim->comm, tmp, FILE_MODE_WRITE, &v));
  { /* hidden test option (docs/reliability.md): the write of snapshot number K fails */
    PetscInt  fail_at = -1;
    PetscCall(PetscOptionsGetInt(NULL, NULL, "-out_test_fail_at", &fail_at, NULL));
    PetscCheck(fail_at < 0 || sim->out.count != fail_at || cache_key, sim->comm, PETSC_ERR_FILE_WRITE, "Injected write failure of snapshot %" PetscInt_FMT " (-out_test_fail_at)", fail_at);
  }
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "grit_version", PETSC_STRING, GRIT_VERSION_STRING));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "time", PETSC_REAL, &t));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "step", PETSC_INT, &step));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "nranks", PETSC_INT, &nranks));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "n_grains", PETSC_INT, &N));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "cell_width", PETSC_REAL, &sim->par.W));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "cell_height", PETSC_REAL, &sim->par.H));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "plate_gap", PETSC_REAL, &sim->par.h));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "grain_diameter", PETSC_REAL, &sim->par.d));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "stiffness", PETSC_REAL, &sim->par.k));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "time_step", PETSC_REAL, &sim->ct.dt));
  PetscCall(PetscOptionsGetAll(NULL, &opts));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "options", PETSC_STRING, opts));
  PetscCall(PetscFree(opts));
  if (cache_key) PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "cache_key", PETSC_STRING, cache_key));
  PetscCall(PetscViewerHDF5PushGroup(v, "/grains"));
  PetscCall(WriteReal(sim, v, "position", 2, g->re[GR_X], g->re[GR_Y]));
  PetscCall(WriteReal(sim, v, "velocity", 2, g->re[GR_VX], g->re[GR_VY]));
  PetscCall(WriteReal(sim, v, "radius", 1, g->re[GR_R], NULL));
  PetscCall(WriteInt(sim, v, "id", g->in[GI_ID]));
  PetscCall(WriteInt(sim, v, "layer", g->in[GI_LAYER]));
  PetscCall(WriteInt(sim, v, "tracer", g->in[GI_TRACER]));
  PetscCall(PetscViewerHDF5PopGroup(v));
  if (!cache_key) PetscCall(GritFluidWrite(&sim->fl, &sim->dom, v));
  PetscCall(PetscViewerDestroy(&v));
  if (!sim->dom.rank) PetscCheck(!rename(tmp, path), PETSC_COMM_SELF, PETSC_ERR_FILE_WRITE, "Could not rename %s to %s", tmp, path);
  PetscCallMPI(MPI_Barrier(sim->comm));
  PetscCall(PetscLogEventEnd(GritLog.write, 0, 0, 0, 0));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* XDMF 3 index of all snapshots: a temporal collection; each time holds the
 * grains (Polyvertex) and, with a fluid, the node fields (2DCoRectMesh) as a
 * spatial collection. */
static void XdmfGrains(FILE *f, const char *h5, long long N)
{
  const char *ints[3] = {"id", "layer", "tracer"};
  fprintf(f, "    <Grid Name=\"grains\" GridType=\"Uniform\">\n");
  fprintf(f, "     <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"%lld\" NodesPerElement=\"1\"/>\n", N);
  fprintf(f, "     <Geometry GeometryType=\"XY\">\n      <DataItem Dimensions=\"%lld 2\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">%s:/grains/position</DataItem>\n     </Geometry>\n", N, h5);
  fprintf(f, "     <Attribute Name=\"velocity\" AttributeType=\"Vector\" Center=\"Node\">\n      <DataItem Dimensions=\"%lld 2\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">%s:/grains/velocity</DataItem>\n     </Attribute>\n", N, h5);
  fprintf(f, "     <Attribute Name=\"radius\" AttributeType=\"Scalar\" Center=\"Node\">\n      <DataItem Dimensions=\"%lld\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">%s:/grains/radius</DataItem>\n     </Attribute>\n", N, h5);
  for (int k = 0; k < 3; k++)
    fprintf(f, "     <Attribute Name=\"%s\" AttributeType=\"Scalar\" Center=\"Node\">\n      <DataItem Dimensions=\"%lld 1\" NumberType=\"Int\" Precision=\"%d\" Format=\"HDF\">%s:/grains/%s</DataItem>\n     </Attribute>\n", ints[k], N, (int)sizeof(PetscInt), h5, ints[k]);
  fprintf(f, "    </Grid>\n");
}

static void XdmfFields(FILE *f, const char *h5, long long mx, long long my, double hx, double hy)
{
  /* grain velocity by components: ParaView's XDMF reader mis-reads 2-component arrays on 2-D meshes */
  const char *fs[6] = {"solid_fraction", "solid_fraction_2d", "pressure", "permeability_over_mu", "grain_velocity_x", "grain_velocity_y"};
  fprintf(f, "    <Grid Name=\"fields\" GridType=\"Uniform\">\n");
  /* a 3-D co-rectilinear mesh one node thick: ParaView reads it reliably (z, y, x order) */
  fprintf(f, "     <Topology TopologyType=\"3DCoRectMesh\" Dimensions=\"1 %lld %lld\"/>\n", my, mx);
  fprintf(f, "     <Geometry GeometryType=\"ORIGIN_DXDYDZ\">\n      <DataItem Dimensions=\"3\" NumberType=\"Float\" Precision=\"8\" Format=\"XML\">0 0 0</DataItem>\n      <DataItem Dimensions=\"3\" NumberType=\"Float\" Precision=\"8\" Format=\"XML\">1 %.17g %.17g</DataItem>\n     </Geometry>\n", hy, hx);
  for (int k = 0; k < 6; k++)
    fprintf(f, "     <Attribute Name=\"%s\" AttributeType=\"Scalar\" Center=\"Node\">\n      <DataItem Dimensions=\"1 %lld %lld\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">%s:/fields/%s</DataItem>\n     </Attribute>\n", fs[k], my, mx, h5, fs[k]);
  fprintf(f, "    </Grid>\n");
}

static PetscErrorCode WriteXdmf(GritSim sim)
{
  GritOutput *out = &sim->out;
  char        path[PETSC_MAX_PATH_LEN], tmp[PETSC_MAX_PATH_LEN];
  FILE       *f;
  PetscFunctionBeginUser;
  if (sim->dom.rank) PetscFunctionReturn(PETSC_SUCCESS);
  PetscCall(PetscSNPrintf(path, sizeof(path), "%s/snapshots.xmf", out->dir));
  PetscCall(PetscSNPrintf(tmp, sizeof(tmp), "%s.tmp", path));
  f = fopen(tmp, "w");
  PetscCheck(f, PETSC_COMM_SELF, PETSC_ERR_FILE_OPEN, "Cannot write %s", tmp);
  fprintf(f, "<?xml version=\"1.0\" ?>\n<!DOCTYPE Xdmf SYSTEM \"Xdmf.dtd\" []>\n<Xdmf Version=\"3.0\">\n <Domain>\n");
  fprintf(f, "  <Grid Name=\"grit\" GridType=\"Collection\" CollectionType=\"Temporal\">\n");
  for (PetscInt s = 0; s < out->count; s++) {
    char h5[64];
    snprintf(h5, sizeof(h5), "snap_%05d.h5", (int)s);
    fprintf(f, "   <Grid Name=\"snap_%05d\" GridType=\"Collection\" CollectionType=\"Spatial\">\n    <Time Value=\"%.9g\"/>\n", (int)s, (double)out->times[s]);
    XdmfGrains(f, h5, (long long)sim->par.N);
    if (sim->fl.on) XdmfFields(f, h5, (long long)sim->dom.Mx, (long long)sim->dom.My, (double)sim->dom.hx, (double)sim->dom.hy);
    fprintf(f, "   </Grid>\n");
  }
  fprintf(f, "  </Grid>\n </Domain>\n</Xdmf>\n");
  if (ferror(f)) {
    fclose(f);
    remove(tmp);
    SETERRQ(PETSC_COMM_SELF, PETSC_ERR_FILE_WRITE, "Error writing %s (disk full?); the previous snapshots.xmf is intact", tmp);
  }
  PetscCheck(!fclose(f), PETSC_COMM_SELF, PETSC_ERR_FILE_WRITE, "Error writing %s", tmp);
  PetscCheck(!rename(tmp, path), PETSC_COMM_SELF, PETSC_ERR_FILE_WRITE, "Could not rename %s to %s", tmp, path);
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritOutputMaybeWrite(GritSim sim)
{
  GritOutput *out = &sim->out;
  PetscBool   due;
  char        path[PETSC_MAX_PATH_LEN];
  PetscFunctionBeginUser;
  if (!out->enabled) PetscFunctionReturn(PETSC_SUCCESS);
  due = (PetscBool)((out->every > 0 && sim->step % out->every == 0) || (out->interval > 0 && sim->t >= out->next_t - 0.5 * sim->ct.dt));
  if (!due) PetscFunctionReturn(PETSC_SUCCESS);
  if (out->interval > 0)
    while (out->next_t <= sim->t + 0.5 * sim->ct.dt) out->next_t += out->interval;
  PetscCall(PetscLogStagePush(GritLog.io));
  PetscCall(PetscSNPrintf(path, sizeof(path), "%s/snap_%05" PetscInt_FMT ".h5", out->dir, out->count));
  { /* a failed write (disk full, ...) stops the run with a clear message; earlier output stays intact */
    GritErrRecord  rec;
    PetscErrorCode ierr;
    PetscCall(GritErrRecordInit(&rec));
    PetscCall(PetscPushErrorHandler(GritRecordErrorHandler, &rec));
    ierr = GritOutputWriteSnapshot(sim, path, NULL);
    PetscCall(PetscPopErrorHandler());
    if (ierr) {
      char           tmp[PETSC_MAX_PATH_LEN + 8];
      PetscLogDouble freeb = -1;
      PetscCall(PetscSNPrintf(tmp, sizeof(tmp), "%s.tmp", path));
      if (!sim->dom.rank) {
        remove(tmp);
        PetscCall(GritFreeBytes(out->dir, &freeb));
      }
      SETERRQ(sim->comm, PETSC_ERR_FILE_WRITE, "Could not write snapshot %s at step %" PetscInt_FMT ", t = %g s (%.3g MB free in -out_dir %s); the earlier snapshots and snapshots.xmf are intact: %s", path, sim->step, (double)sim->t, freeb / 1e6, out->dir, rec.msg);
    }
  }
  if (out->count >= out->timescap) {
    PetscReal *t;
    out->timescap = PetscMax(16, 2 * out->timescap);
    PetscCall(PetscMalloc1(out->timescap, &t));
    if (out->count) PetscCall(PetscArraycpy(t, out->times, out->count));
    PetscCall(PetscFree(out->times));
    out->times = t;
  }
  out->times[out->count++] = sim->t;
  PetscCall(WriteXdmf(sim));
  PetscCall(PetscLogStagePop());
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* The cache_key attribute as written by grit (a fixed-length string), or NULL when
 * it is absent or of another type (a file edited by another tool): no match. */
static PetscErrorCode ReadKey(PetscViewer v, char **key)
{
  hid_t fid, att, t;
  PetscFunctionBeginUser;
  *key = NULL;
  PetscCall(PetscViewerHDF5GetFileId(v, &fid));
  if (H5Aexists(fid, "cache_key") <= 0) PetscFunctionReturn(PETSC_SUCCESS);
  att = H5Aopen(fid, "cache_key", H5P_DEFAULT);
  PetscCheck(att >= 0, PETSC_COMM_SELF, PETSC_ERR_LIB, "HDF5 could not open the attribute cache_key");
  t = H5Aget_type(att);
  if (H5Tget_class(t) == H5T_STRING && H5Tis_variable_str(t) == 0) {
    const size_t n = H5Tget_size(t);
    PetscCall(PetscCalloc1(n + 1, key));
    if (H5Aread(att, t, *key) < 0) PetscCall(PetscFree(*key));
  }
  PetscCheck(H5Tclose(t) >= 0 && H5Aclose(att) >= 0, PETSC_COMM_SELF, PETSC_ERR_LIB, "HDF5 error closing cache_key");
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Read the grains of a grit snapshot; each rank keeps those in its region.
 * With key != NULL, *match tells whether the file's cache_key equals key
 * (nothing is added when it does not). */
PetscErrorCode GritReadGrains(GritSim sim, const char *path, PetscReal *t, PetscBool *match, const char *key)
{
  PetscViewer v;
  Vec         pos, vel, rad;
  IS          lay, trc;
  PetscInt    N = -1;
  const PetscScalar *p, *u, *r;
  const PetscInt    *l, *tr;
  PetscBool   has;
  PetscFunctionBeginUser;
  PetscCall(PetscTestFile(path, 'r', &has));
  PetscCheck(has, sim->comm, PETSC_ERR_FILE_OPEN, "Cannot read grit snapshot %s", path);
  PetscCall(PetscViewerHDF5Open(PETSC_COMM_SELF, path, FILE_MODE_READ, &v));
  PetscCall(PetscViewerHDF5HasAttribute(v, "/", "n_grains", &has));
  PetscCheck(has, PETSC_COMM_SELF, PETSC_ERR_FILE_UNEXPECTED, "%s is not a grit snapshot (no n_grains attribute)", path);
  PetscCall(PetscViewerHDF5ReadAttribute(v, "/", "n_grains", PETSC_INT, NULL, &N));
  PetscCall(PetscViewerHDF5ReadAttribute(v, "/", "time", PETSC_REAL, NULL, t));
  if (key) {
    char *fkey = NULL;
    PetscCall(ReadKey(v, &fkey));
    PetscCall(PetscStrcmp(fkey ? fkey : "", key, match));
    PetscCall(PetscFree(fkey));
    if (!*match) {
      PetscCall(PetscViewerDestroy(&v));
      PetscFunctionReturn(PETSC_SUCCESS);
    }
  }
  PetscCheck(N == sim->par.N, sim->comm, PETSC_ERR_ARG_INCOMP, "Snapshot %s holds %" PetscInt_FMT " grains but -grain_count is %" PetscInt_FMT, path, N, sim->par.N);
  PetscCall(VecCreate(PETSC_COMM_SELF, &pos));
  PetscCall(VecSetSizes(pos, 2 * N, 2 * N));
  PetscCall(VecSetBlockSize(pos, 2));
  PetscCall(VecSetType(pos, VECSEQ));
  PetscCall(VecDuplicate(pos, &vel));
  PetscCall(VecCreateSeq(PETSC_COMM_SELF, N, &rad));
  PetscCall(ISCreate(PETSC_COMM_SELF, &lay));
  PetscCall(ISCreate(PETSC_COMM_SELF, &trc));
  PetscCall(PetscObjectSetName((PetscObject)pos, "position"));
  PetscCall(PetscObjectSetName((PetscObject)vel, "velocity"));
  PetscCall(PetscObjectSetName((PetscObject)rad, "radius"));
  PetscCall(PetscObjectSetName((PetscObject)lay, "layer"));
  PetscCall(PetscObjectSetName((PetscObject)trc, "tracer"));
  PetscCall(PetscViewerHDF5PushGroup(v, "/grains"));
  PetscCall(VecLoad(pos, v));
  PetscCall(VecLoad(vel, v));
  PetscCall(VecLoad(rad, v));
  PetscCall(ISLoad(lay, v));
  PetscCall(ISLoad(trc, v));
  PetscCall(PetscViewerHDF5PopGroup(v));
  PetscCall(PetscViewerDestroy(&v));
  PetscCall(VecGetArrayRead(pos, &p));
  PetscCall(VecGetArrayRead(vel, &u));
  PetscCall(VecGetArrayRead(rad, &r));
  PetscCall(ISGetIndices(lay, &l));
  PetscCall(ISGetIndices(trc, &tr));
  for (PetscInt i = 0; i < N; i++) {
    const PetscInt n0 = sim->gr.nown;
    PetscCall(GritSimAddGrain(sim, i, PetscRealPart(p[2 * i]), PetscRealPart(p[2 * i + 1]), PetscRealPart(u[2 * i]), PetscRealPart(u[2 * i + 1]), PetscRealPart(r[i])));
    if (sim->gr.nown > n0) {
      sim->gr.in[GI_LAYER][n0]  = l[i];
      sim->gr.in[GI_TRACER][n0] = tr[i];
    }
  }
  PetscCall(ISRestoreIndices(lay, &l));
  PetscCall(ISRestoreIndices(trc, &tr));
  PetscCall(VecRestoreArrayRead(pos, &p));
  PetscCall(VecRestoreArrayRead(vel, &u));
  PetscCall(VecRestoreArrayRead(rad, &r));
  PetscCall(VecDestroy(&pos));
  PetscCall(VecDestroy(&vel));
  PetscCall(VecDestroy(&rad));
  PetscCall(ISDestroy(&lay));
  PetscCall(ISDestroy(&trc));
  if (match) *match = PETSC_TRUE;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritOutputDestroy(GritOutput *out)
{
  PetscFunctionBeginUser;
  PetscCall(PetscFree(out->times));
  PetscFunctionReturn(PETSC_SUCCESS);
}
