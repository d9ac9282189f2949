/* HDF5 snapshots (-out_): grains sorted by permanent id through the id-order scatter, written
 * collectively with PETSc's HDF5 viewer, so the file content does not depend on the rank count;
 * the fluid's node fields from its field table. Every file is written under a temporary name and
 * renamed when complete; the XDMF index (snapshots.xmf) likewise. */
#include "io.h"
#include "../fluid/grid.h"
#include <petscviewerhdf5.h>
#include <stddef.h>
#include <stdio.h>
#include <unistd.h>

static PetscLogEvent IO_Write;

static const GritOption OutputOpts[] = {
  {"-dir", GRIT_OPT_STRING, offsetof(GritOutput, dir), PETSC_MAX_PATH_LEN, 0, "out", 0, 0, 0, "-", "Output directory (snapshots snap_NNNNN.h5 and snapshots.xmf)", NULL, "a writable directory with room for a snapshot (checked before compute)"},
  {"-interval", GRIT_OPT_REAL, offsetof(GritOutput, interval), 0, 0, NULL, 0, INFINITY, 0, "s", "Snapshot interval in simulated time; 0: off", NULL, NULL},
  {"-every", GRIT_OPT_INT, offsetof(GritOutput, every), 0, 0, NULL, 0, INFINITY, 0, "steps", "Snapshot interval in steps; 0: off", NULL, NULL},
  {"-overwrite", GRIT_OPT_BOOL, offsetof(GritOutput, overwrite), 0, 0, NULL, 0, 0, 0, "-", "Replace the output of another run in -out_dir (its snapshots, index, diagnostic snapshots) and its checkpoints in -checkpoint_dir", NULL, NULL},
  {"-test_fail_at", GRIT_OPT_INT, offsetof(GritOutput, test_fail_at), 0, -1, NULL, -INFINITY, INFINITY, GRIT_OPT_HIDDEN, "-", "test: the write of snapshot number K fails", NULL, NULL},
};
const GritOptionTable GritOutputOptions = {"out_", "Output", OutputOpts, GRIT_NOPTS(OutputOpts), NULL};

PetscErrorCode GritOutputSetFromOptions(GritOutput *out, MPI_Comm comm)
{
  PetscFunctionBeginUser;
  if (!IO_Write) PetscCall(PetscLogEventRegister("GritWrite", DM_CLASSID, &IO_Write));
  PetscCall(GritOptionsRead(comm, &GritOutputOptions, out));
  out->enabled = (PetscBool)(out->interval > 0 || out->every > 0);
  out->lock.fd = -1;
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Bytes of one snapshot (an estimate: datasets plus attributes and the options string). */
static PetscLogDouble SnapshotBytes(GritDem *dem, GritFluid fl)
{
  PetscLogDouble b = 16384 + dem->par.N * (5.0 * sizeof(PetscReal) + 3.0 * sizeof(PetscInt));
  if (fl && GritFluidOn(fl)) b += 8.0 * sizeof(PetscReal) * dem->dom.Mx * dem->dom.My;
  return b;
}

/* Create the output directory and prove it writable before any computing; refuse it if not
 * even one snapshot fits, warn if not all of the run's do. */
PetscErrorCode GritOutputPrepare(GritOutput *out, GritDem *dem, GritFluid fl, PetscReal t_final, PetscInt max_steps, PetscBool dry)
{
  PetscLogDouble       freeb;
  const PetscLogDouble one = SnapshotBytes(dem, fl);
  PetscLogDouble       n   = 1;
  PetscFunctionBeginUser;
  /* a snapshot at most every step: a shorter interval would never advance the next output time */
  PetscCheck(out->interval == 0 || out->interval >= dem->dt, dem->comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -out_interval = %g s is out of range: allowed 0 (off) or at least the time step dt = %g s", (double)out->interval, (double)dem->dt);
  if (!out->enabled) PetscFunctionReturn(PETSC_SUCCESS);
  if (dry) PetscCall(GritDirCheck(dem->comm, out->dir, "-out_dir", one, "one snapshot", &freeb));
  else PetscCall(GritDirPrepare(dem->comm, out->dir, "-out_dir", one, "one snapshot", &freeb));
  if (out->interval > 0) n = PetscFloorReal(t_final / out->interval) + 1;
  else if (out->every > 0) {
    PetscLogDouble steps = t_final / dem->dt;
    if (max_steps >= 0) steps = PetscMin(steps, (PetscLogDouble)max_steps);
    n = PetscFloorReal(steps / out->every) + 1;
  }
  if (freeb >= 0 && freeb < n * one) PetscCall(PetscPrintf(dem->comm, "grit: WARNING: output directory %s has %.3g MB free, the %.0f snapshots of this run need about %.3g MB\n", out->dir, freeb / 1e6, (double)n, n * one / 1e6));
  out->next_t = 0;
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode WriteReal(GritDem *dem, PetscViewer v, const char *name, PetscInt bs, const PetscReal *c0, const PetscReal *c1)
{
  Vec glob;
  PetscFunctionBeginUser;
  PetscCall(GritGrainsToIdOrder(dem, bs, c0, c1, &glob));
  PetscCall(PetscObjectSetName((PetscObject)glob, name));
  PetscCall(VecView(glob, v));
  PetscCall(VecDestroy(&glob));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* Integer tags are written as an IS (PETSc's integer datasets) in id order. */
static PetscErrorCode WriteInt(GritDem *dem, PetscViewer v, const char *name, const PetscInt *c)
{
  GritGrains        *g = &dem->gr;
  Vec                glob;
  IS                 out;
  PetscReal         *r;
  const PetscScalar *b;
  PetscInt           n, *vals;
  PetscFunctionBeginUser;
  PetscCall(PetscMalloc1(g->nown + 1, &r));
  for (PetscInt i = 0; i < g->nown; i++) r[i] = (PetscReal)c[i];
  PetscCall(GritGrainsToIdOrder(dem, 1, r, NULL, &glob));
  PetscCall(PetscFree(r));
  PetscCall(VecGetLocalSize(glob, &n));
  PetscCall(PetscMalloc1(n, &vals));
  PetscCall(VecGetArrayRead(glob, &b));
  for (PetscInt i = 0; i < n; i++) vals[i] = (PetscInt)PetscRealPart(b[i]);
  PetscCall(VecRestoreArrayRead(glob, &b));
  PetscCall(ISCreateGeneral(dem->comm, n, vals, PETSC_OWN_POINTER, &out));
  PetscCall(PetscObjectSetName((PetscObject)out, name));
  PetscCall(ISView(out, v));
  PetscCall(ISDestroy(&out));
  PetscCall(VecDestroy(&glob));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritSnapshotWrite(GritDem *dem, GritFluid fl, const char *path, const GritRunStamp *stamp, const char *cache_key)
{
  GritGrains *g = &dem->gr;
  PetscViewer v;
  char        tmp[PETSC_MAX_PATH_LEN], *opts;
  PetscInt    nranks = dem->dom.size, step = dem->step, N = dem->par.N;
  PetscReal   t = dem->t;
  PetscFunctionBeginUser;
  PetscCall(PetscLogEventBegin(IO_Write, 0, 0, 0, 0));
  PetscCall(PetscSNPrintf(tmp, sizeof(tmp), "%s.tmp", path));
  PetscCall(PetscViewerHDF5Open(dem->comm, tmp, FILE_MODE_WRITE, &v));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "grit_version", PETSC_STRING, GRIT_VERSION_STRING));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "time", PETSC_REAL, &t));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "step", PETSC_INT, &step));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "nranks", PETSC_INT, &nranks));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "n_grains", PETSC_INT, &N));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "cell_width", PETSC_REAL, &dem->par.W));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "cell_height", PETSC_REAL, &dem->par.H));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "plate_gap", PETSC_REAL, &dem->par.h));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "grain_diameter", PETSC_REAL, &dem->par.d));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "stiffness", PETSC_REAL, &dem->par.k));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "time_step", PETSC_REAL, &dem->dt));
  PetscCall(PetscOptionsGetAll(NULL, &opts));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "options", PETSC_STRING, opts));
  PetscCall(PetscFree(opts));
  if (stamp) PetscCall(GritRunStampWrite(stamp, v));
  if (cache_key) PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "cache_key", PETSC_STRING, cache_key));
  PetscCall(PetscViewerHDF5PushGroup(v, "/grains"));
  PetscCall(WriteReal(dem, v, "position", 2, g->re[GR_X], g->re[GR_Y]));
  PetscCall(WriteReal(dem, v, "velocity", 2, g->re[GR_VX], g->re[GR_VY]));
  PetscCall(WriteReal(dem, v, "radius", 1, g->re[GR_R], NULL));
  PetscCall(WriteInt(dem, v, "id", g->in[GI_ID]));
  PetscCall(WriteInt(dem, v, "layer", g->in[GI_LAYER]));
  PetscCall(WriteInt(dem, v, "tracer", g->in[GI_TRACER]));
  PetscCall(PetscViewerHDF5PopGroup(v));
  if (fl) PetscCall(GritFluidWriteFields(fl, v));
  PetscCall(PetscViewerDestroy(&v));
  if (!dem->dom.rank) PetscCheck(!rename(tmp, path), PETSC_COMM_SELF, PETSC_ERR_FILE_WRITE, "Could not rename %s to %s", tmp, path);
  PetscCallMPI(MPI_Barrier(dem->comm));
  PetscCall(PetscLogEventEnd(IO_Write, 0, 0, 0, 0));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* XDMF 3 index of all snapshots: one temporal collection per block, "grains" (Polyvertex) and,
 * with a fluid, "fields" (a co-rectilinear mesh), each holding one uniform grid per snapshot with
 * its time. ParaView's XDMF reader names a block after the collection it comes from, so the
 * names stay "grains" and "fields" at every time (one spatial collection per time would give
 * grains, grains[1], ...). The field list is the fluid's table (vectors by their components:
 * ParaView's XDMF reader mis-reads 2-component arrays on 2-D meshes). */
static void XdmfGrains(FILE *f, const char *h5, long long N, int s, double t)
{
  const char *ints[3] = {"id", "layer", "tracer"};
  fprintf(f, "   <Grid Name=\"grains_%05d\" GridType=\"Uniform\">\n    <Time Value=\"%.9g\"/>\n", s, t);
  fprintf(f, "    <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"%lld\" NodesPerElement=\"1\"/>\n", N);
  fprintf(f, "    <Geometry GeometryType=\"XY\">\n     <DataItem Dimensions=\"%lld 2\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">%s:/grains/position</DataItem>\n    </Geometry>\n", N, h5);
  fprintf(f, "    <Attribute Name=\"velocity\" AttributeType=\"Vector\" Center=\"Node\">\n     <DataItem Dimensions=\"%lld 2\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">%s:/grains/velocity</DataItem>\n    </Attribute>\n", N, h5);
  fprintf(f, "    <Attribute Name=\"radius\" AttributeType=\"Scalar\" Center=\"Node\">\n     <DataItem Dimensions=\"%lld\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">%s:/grains/radius</DataItem>\n    </Attribute>\n", N, h5);
  for (int k = 0; k < 3; k++)
    fprintf(f, "    <Attribute Name=\"%s\" AttributeType=\"Scalar\" Center=\"Node\">\n     <DataItem Dimensions=\"%lld 1\" NumberType=\"Int\" Precision=\"%d\" Format=\"HDF\">%s:/grains/%s</DataItem>\n    </Attribute>\n", ints[k], N, (int)sizeof(PetscInt), h5, ints[k]);
  fprintf(f, "   </Grid>\n");
}

static void XdmfFields(FILE *f, const char *h5, long long mx, long long my, double hx, double hy, int s, double t)
{
  fprintf(f, "   <Grid Name=\"fields_%05d\" GridType=\"Uniform\">\n    <Time Value=\"%.9g\"/>\n", s, t);
  /* a 3-D co-rectilinear mesh one node thick: ParaView reads it reliably (z, y, x order) */
  fprintf(f, "    <Topology TopologyType=\"3DCoRectMesh\" Dimensions=\"1 %lld %lld\"/>\n", my, mx);
  fprintf(f, "    <Geometry GeometryType=\"ORIGIN_DXDYDZ\">\n     <DataItem Dimensions=\"3\" NumberType=\"Float\" Precision=\"8\" Format=\"XML\">0 0 0</DataItem>\n     <DataItem Dimensions=\"3\" NumberType=\"Float\" Precision=\"8\" Format=\"XML\">1 %.17g %.17g</DataItem>\n    </Geometry>\n", hy, hx);
  for (PetscInt k = 0; k < GritFluidNFields; k++)
    if (GritFluidFields[k].ncomp == 1)
      fprintf(f, "    <Attribute Name=\"%s\" AttributeType=\"Scalar\" Center=\"Node\">\n     <DataItem Dimensions=\"1 %lld %lld\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">%s:/fields/%s</DataItem>\n    </Attribute>\n", GritFluidFields[k].name, my, mx, h5, GritFluidFields[k].name);
  fprintf(f, "   </Grid>\n");
}

static PetscErrorCode WriteXdmf(GritOutput *out, GritDem *dem, GritFluid fl)
{
  char      path[PETSC_MAX_PATH_LEN], tmp[PETSC_MAX_PATH_LEN];
  FILE     *f;
  PetscInt  Mx = 0, My = 0;
  PetscReal hx = 0, hy = 0;
  PetscFunctionBeginUser;
  if (dem->dom.rank) PetscFunctionReturn(PETSC_SUCCESS);
  if (fl && GritFluidOn(fl)) PetscCall(GritFluidGridSize(fl, &Mx, &My, &hx, &hy));
  PetscCall(PetscSNPrintf(path, sizeof(path), "%s/snapshots.xmf", out->dir));
  PetscCall(PetscSNPrintf(tmp, sizeof(tmp), "%s.tmp", path));
  f = fopen(tmp, "w");
  PetscCheck(f, PETSC_COMM_SELF, PETSC_ERR_FILE_OPEN, "Cannot write %s", tmp);
  fprintf(f, "<?xml version=\"1.0\" ?>\n<!DOCTYPE Xdmf SYSTEM \"Xdmf.dtd\" []>\n<Xdmf Version=\"3.0\">\n <Domain>\n");
  for (int blk = 0; blk < (Mx ? 2 : 1); blk++) {
    fprintf(f, "  <Grid Name=\"%s\" GridType=\"Collection\" CollectionType=\"Temporal\">\n", blk ? "fields" : "grains");
    for (PetscInt s = 0; s < out->count; s++) {
      char h5[64];
      snprintf(h5, sizeof(h5), "snap_%05d.h5", (int)s);
      if (!blk) XdmfGrains(f, h5, (long long)dem->par.N, (int)s, (double)out->times[s]);
      else XdmfFields(f, h5, (long long)Mx, (long long)My, (double)hx, (double)hy, (int)s, (double)out->times[s]);
    }
    fprintf(f, "  </Grid>\n");
  }
  fprintf(f, " </Domain>\n</Xdmf>\n");
  if (ferror(f)) {
    fclose(f);
    remove(tmp);
    SETERRQ(PETSC_COMM_SELF, PETSC_ERR_FILE_WRITE, "Error writing %s (disk full?); the previous snapshots.xmf is intact", tmp);
  }
  PetscCheck(!fclose(f), PETSC_COMM_SELF, PETSC_ERR_FILE_WRITE, "Error writing %s", tmp);
  PetscCheck(!rename(tmp, path), PETSC_COMM_SELF, PETSC_ERR_FILE_WRITE, "Could not rename %s to %s", tmp, path);
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritOutputWriteNow(GritOutput *out, GritDem *dem, GritFluid fl)
{
  PetscFunctionBeginUser;
  if (out->count > 0 && out->times[out->count - 1] >= dem->t - 0.5 * dem->dt) PetscFunctionReturn(PETSC_SUCCESS);
  out->force = PETSC_TRUE;
  PetscCall(GritOutputMaybeWrite(out, dem, fl));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritOutputMaybeWrite(GritOutput *out, GritDem *dem, GritFluid fl)
{
  PetscBool due;
  char      path[PETSC_MAX_PATH_LEN];
  PetscFunctionBeginUser;
  if (!out->enabled) PetscFunctionReturn(PETSC_SUCCESS);
  due = (PetscBool)(out->force || (out->every > 0 && dem->step % out->every == 0) || (out->interval > 0 && dem->t >= out->next_t - 0.5 * dem->dt));
  out->force = PETSC_FALSE;
  if (!due) PetscFunctionReturn(PETSC_SUCCESS);
  if (out->interval > 0)
    while (out->next_t <= dem->t + 0.5 * dem->dt) out->next_t += out->interval;
  PetscCall(PetscSNPrintf(path, sizeof(path), "%s/snap_%05" PetscInt_FMT ".h5", out->dir, out->count));
  { /* a failed write (disk full, ...) stops the run with a clear message; earlier output stays intact */
    GritErrRecord  rec;
    PetscErrorCode ierr;
    PetscCall(GritErrRecordInit(&rec));
    PetscCall(PetscPushErrorHandler(GritRecordErrorHandler, &rec));
    ierr = out->count == out->test_fail_at ? PETSC_ERR_FILE_WRITE : GritSnapshotWrite(dem, fl, path, &out->stamp, NULL);
    if (ierr && !rec.code) PetscCall(PetscSNPrintf(rec.msg, sizeof rec.msg, "Injected write failure of snapshot %" PetscInt_FMT " (-out_test_fail_at)", out->test_fail_at));
    PetscCall(PetscPopErrorHandler());
    if (ierr) {
      char           tmp[PETSC_MAX_PATH_LEN + 8];
      PetscLogDouble freeb = -1;
      PetscCall(PetscSNPrintf(tmp, sizeof(tmp), "%s.tmp", path));
      if (!dem->dom.rank) {
        remove(tmp);
        PetscCall(GritFreeBytes(out->dir, &freeb));
      }
      SETERRQ(dem->comm, PETSC_ERR_FILE_WRITE, "Could not write snapshot %s at step %" PetscInt_FMT ", t = %g s (%.3g MB free in -out_dir %s); the earlier snapshots and snapshots.xmf are intact: %s", path, dem->step, (double)dem->t, freeb / 1e6, out->dir, rec.msg);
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
  out->times[out->count++] = dem->t;
  PetscCall(WriteXdmf(out, dem, fl));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* The cache_key attribute as written by grit (a fixed-length string), or NULL when it is absent
 * or of another type (a file edited by another tool): no match. */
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

PetscErrorCode GritSnapshotReadGrains(GritDem *dem, const char *path, PetscReal *t, PetscBool *match, const char *key)
{
  PetscViewer        v;
  Vec                pos, vel, rad;
  IS                 lay, trc;
  PetscInt           N = -1;
  const PetscScalar *p, *u, *r;
  const PetscInt    *l, *tr;
  PetscBool          has;
  PetscFunctionBeginUser;
  PetscCall(PetscTestFile(path, 'r', &has));
  PetscCheck(has, dem->comm, PETSC_ERR_FILE_OPEN, "Cannot read grit snapshot %s", path);
  PetscCall(PetscViewerHDF5Open(PETSC_COMM_SELF, path, FILE_MODE_READ, &v));
  PetscCall(PetscViewerHDF5HasAttribute(v, "/", "n_grains", &has));
  if (!has) {
    PetscBool ck;
    PetscCall(PetscViewerHDF5HasAttribute(v, "/", "checkpoint_format", &ck));
    PetscCheck(!ck, PETSC_COMM_SELF, PETSC_ERR_FILE_UNEXPECTED, "%s is a grit checkpoint, not a snapshot: continue that run with -grit_restart %s", path, path);
  }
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
  PetscCheck(N == dem->par.N, dem->comm, PETSC_ERR_ARG_INCOMP, "Snapshot %s holds %" PetscInt_FMT " grains but -grain_count is %" PetscInt_FMT, path, N, dem->par.N);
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
    const PetscInt n0 = dem->gr.nown;
    PetscCall(GritDemAddGrain(dem, i, PetscRealPart(p[2 * i]), PetscRealPart(p[2 * i + 1]), PetscRealPart(u[2 * i]), PetscRealPart(u[2 * i + 1]), PetscRealPart(r[i])));
    if (dem->gr.nown > n0) {
      dem->gr.in[GI_LAYER][n0]  = l[i];
      dem->gr.in[GI_TRACER][n0] = tr[i];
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

/* Before any compute: path (option) names a readable grit snapshot of N grains (rank 0 reads
 * its attributes with HDF5 directly, without PETSc's error stack) */
PetscErrorCode GritSnapshotCheckFile(MPI_Comm comm, const char *path, const char *option, PetscInt N)
{
  PetscMPIInt rank;
  char        why[PETSC_MAX_PATH_LEN + 256] = "";
  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Comm_rank(comm, &rank));
  if (!rank) {
    H5E_auto2_t fn;
    void       *data;
    hid_t       f;
    H5Eget_auto2(H5E_DEFAULT, &fn, &data);
    H5Eset_auto2(H5E_DEFAULT, NULL, NULL);
    f = access(path, R_OK) ? -1 : H5Fopen(path, H5F_ACC_RDONLY, H5P_DEFAULT);
    if (f < 0) snprintf(why, sizeof why, "%s %s: cannot read it as an HDF5 file", option, path);
    else {
      long long n = -1;
      if (H5Aexists(f, "checkpoint_format") > 0) snprintf(why, sizeof why, "%s %s is a grit checkpoint, not a snapshot: continue that run with -grit_restart %s", option, path, path);
      else if (H5Aexists(f, "n_grains") <= 0) snprintf(why, sizeof why, "%s %s is not a grit snapshot (no n_grains attribute)", option, path);
      else {
        hid_t a = H5Aopen(f, "n_grains", H5P_DEFAULT);
        if (a < 0 || H5Aread(a, H5T_NATIVE_LLONG, &n) < 0) n = -1;
        if (a >= 0) H5Aclose(a);
        if (n != (long long)N) snprintf(why, sizeof why, "%s %s holds %lld grains but -grain_count is %" PetscInt_FMT, option, path, n, N);
      }
      H5Fclose(f);
    }
    H5Eset_auto2(H5E_DEFAULT, fn, data);
  }
  PetscCallMPI(MPI_Bcast(why, (PetscMPIInt)sizeof why, MPI_CHAR, 0, comm));
  PetscCheck(!why[0], comm, PETSC_ERR_FILE_UNEXPECTED, "%s", why);
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* ---- checkpoint state: the snapshot counter, the next output time, the times so far (for
   the XDMF index of a restarted run) ---- */
static PetscErrorCode OutputSave(void *ctx, PetscViewer v)
{
  GritOutput *out = (GritOutput *)ctx;
  MPI_Comm    comm;
  PetscMPIInt rank;
  PetscFunctionBeginUser;
  PetscCall(PetscObjectGetComm((PetscObject)v, &comm));
  PetscCallMPI(MPI_Comm_rank(comm, &rank));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "output_count", PETSC_INT, &out->count));
  PetscCall(PetscViewerHDF5WriteAttribute(v, "/", "output_next_time", PETSC_REAL, &out->next_t));
  if (out->count > 0) {
    Vec          tv;
    PetscScalar *a;
    PetscCall(VecCreateMPI(comm, rank ? 0 : out->count, out->count, &tv));
    PetscCall(VecGetArray(tv, &a));
    if (!rank)
      for (PetscInt k = 0; k < out->count; k++) a[k] = out->times[k];
    PetscCall(VecRestoreArray(tv, &a));
    PetscCall(PetscObjectSetName((PetscObject)tv, "output_times"));
    PetscCall(PetscViewerHDF5PushGroup(v, "/"));
    PetscCall(VecView(tv, v));
    PetscCall(PetscViewerHDF5PopGroup(v));
    PetscCall(VecDestroy(&tv));
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode OutputLoad(void *ctx, PetscViewer v)
{
  GritOutput        *out = (GritOutput *)ctx;
  MPI_Comm           comm;
  PetscMPIInt        rank;
  const PetscScalar *a;
  PetscFunctionBeginUser;
  PetscCall(PetscObjectGetComm((PetscObject)v, &comm));
  PetscCallMPI(MPI_Comm_rank(comm, &rank));
  PetscCall(PetscViewerHDF5ReadAttribute(v, "/", "output_count", PETSC_INT, NULL, &out->count));
  PetscCall(PetscViewerHDF5ReadAttribute(v, "/", "output_next_time", PETSC_REAL, NULL, &out->next_t));
  if (out->count > 0) {
    Vec tv;
    PetscCall(PetscFree(out->times));
    out->timescap = PetscMax(16, 2 * out->count);
    PetscCall(PetscMalloc1(out->timescap, &out->times));
    PetscCall(VecCreateMPI(comm, rank ? 0 : out->count, out->count, &tv));
    PetscCall(PetscObjectSetName((PetscObject)tv, "output_times"));
    PetscCall(PetscViewerHDF5PushGroup(v, "/"));
    PetscCall(VecLoad(tv, v));
    PetscCall(PetscViewerHDF5PopGroup(v));
    PetscCall(VecGetArrayRead(tv, &a));
    if (!rank)
      for (PetscInt k = 0; k < out->count; k++) out->times[k] = PetscRealPart(a[k]);
    PetscCall(VecRestoreArrayRead(tv, &a));
    PetscCallMPI(MPI_Bcast(out->times, (PetscMPIInt)out->count, MPIU_REAL, 0, comm));
    PetscCall(VecDestroy(&tv));
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritOutputStateModule(GritOutput *out, GritStateModule *m)
{
  PetscFunctionBeginUser;
  PetscCall(GritStateModuleSet(m, "output", NULL, OutputSave, OutputLoad, out));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritOutputDestroy(GritOutput *out)
{
  PetscFunctionBeginUser;
  PetscCall(GritDirUnlock(&out->lock));
  PetscCall(PetscFree(out->times));
  PetscFunctionReturn(PETSC_SUCCESS);
}
