/* Checksums of a checkpoint file (rank 0, HDF5 directly, after PETSc's collective write has
 * closed the file).
 *
 * Seal: the CRC-32 (zlib's) of the bytes of every dataset and of every attribute, in the type
 * each is stored in, read back from the file - so the record does not depend on the ranks that
 * wrote it - is written as the root attribute "checksums" (one line "name crc bytes" per item,
 * in the order HDF5 lists them), then "checkpoint_complete" = 1.
 *
 * Verify: the record recomputed and compared line by line; besides, every floating-point dataset
 * finite, the time finite and >= 0, the step >= 0, and the grain ids of /grains/id exactly
 * 0 .. N-1 in order (the file is in id order). Any failure - a file HDF5 cannot open (truncated),
 * a missing or changed item, a planted fault - is a sentence naming what. */
#include "io.h"
#include <hdf5.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct {
  char  *text; /* the record being built */
  size_t len, cap;
  char   bad[512];
  char   obj[320]; /* the object whose attributes are being walked */
  hid_t  fid;
} Walk;

static void Append(Walk *w, const char *name, unsigned crc, unsigned long long nbytes)
{
  char line[512];
  int  n = snprintf(line, sizeof line, "%s %08x %llu\n", name, crc, nbytes);
  if (n <= 0 || !w->text) return;
  if (w->len + (size_t)n + 1 > w->cap) {
    char *t = (char *)realloc(w->text, 2 * w->cap + (size_t)n + 1);
    if (!t) {
      snprintf(w->bad, sizeof w->bad, "out of memory");
      return;
    }
    w->text = t;
    w->cap  = 2 * w->cap + (size_t)n + 1;
  }
  memcpy(w->text + w->len, line, (size_t)n + 1);
  w->len += (size_t)n;
}

/* the memory type to read an item in: native numbers, the stored type for strings */
static hid_t MemType(hid_t t)
{
  if (H5Tget_class(t) == H5T_STRING) return H5Tcopy(t);
  return H5Tget_native_type(t, H5T_DIR_ASCEND);
}

static herr_t AttrCB(hid_t loc, const char *aname, const H5A_info_t *ai, void *data)
{
  Walk              *w = (Walk *)data;
  hid_t              a, t, mt, sp;
  hssize_t           np;
  size_t             sz;
  void              *buf;
  char               full[400];
  unsigned long long nb;
  (void)ai;
  if (!strcmp(w->obj, "/") && (!strcmp(aname, "checksums") || !strcmp(aname, "checkpoint_complete"))) return 0;
  snprintf(full, sizeof full, "%s@%s", w->obj, aname);
  a  = H5Aopen(loc, aname, H5P_DEFAULT);
  t  = a >= 0 ? H5Aget_type(a) : -1;
  mt = t >= 0 ? MemType(t) : -1;
  sp = a >= 0 ? H5Aget_space(a) : -1;
  np = sp >= 0 ? H5Sget_simple_extent_npoints(sp) : -1;
  sz = mt >= 0 ? H5Tget_size(mt) : 0;
  if (a < 0 || t < 0 || mt < 0 || np < 0 || !sz) snprintf(w->bad, sizeof w->bad, "attribute %s cannot be read", full);
  else {
    nb  = (unsigned long long)np * sz;
    buf = calloc(nb + 1, 1);
    if (!buf || H5Aread(a, mt, buf) < 0) snprintf(w->bad, sizeof w->bad, "attribute %s cannot be read", full);
    else Append(w, full, GritCRC32(0, buf, nb), nb);
    free(buf);
  }
  if (sp >= 0) H5Sclose(sp);
  if (mt >= 0) H5Tclose(mt);
  if (t >= 0) H5Tclose(t);
  if (a >= 0) H5Aclose(a);
  return w->bad[0] ? -1 : 0;
}

/* the bytes of a dataset, read in slabs of rows; floating-point values must be finite */
static void HashDataset(Walk *w, hid_t d, const char *name)
{
  hid_t              t = H5Dget_type(d), mt = t >= 0 ? MemType(t) : -1, fs = H5Dget_space(d);
  int                rank = fs >= 0 ? H5Sget_simple_extent_ndims(fs) : -1;
  hsize_t            dims[8], row = 1, done = 0;
  size_t             es = mt >= 0 ? H5Tget_size(mt) : 0;
  const int          isdbl = mt >= 0 && H5Tget_class(mt) == H5T_FLOAT && es == sizeof(double), isflt = mt >= 0 && H5Tget_class(mt) == H5T_FLOAT && es == sizeof(float);
  unsigned           crc = 0;
  unsigned long long nb  = 0;
  if (t < 0 || mt < 0 || fs < 0 || rank < 0 || rank > 8 || !es) {
    snprintf(w->bad, sizeof w->bad, "dataset %s cannot be read", name);
    goto end;
  }
  H5Sget_simple_extent_dims(fs, dims, NULL);
  for (int k = 1; k < rank; k++) row *= dims[k];
  {
    const hsize_t n0    = rank ? dims[0] : 1;
    const hsize_t slab  = PetscMax((hsize_t)1, (hsize_t)(8 << 20) / (row * es)); /* rows per read: about 8 MB */
    char         *buf   = (char *)malloc((size_t)(PetscMin(slab, n0) * row * es) + 1);
    if (!buf) {
      snprintf(w->bad, sizeof w->bad, "out of memory reading dataset %s", name);
      goto end;
    }
    while (done < n0 && !w->bad[0]) {
      const hsize_t m = PetscMin(slab, n0 - done);
      hsize_t       start[8] = {0}, count[8];
      hid_t         ms;
      herr_t        err;
      for (int k = 0; k < rank; k++) count[k] = dims[k];
      if (rank) {
        start[0] = done;
        count[0] = m;
        H5Sselect_hyperslab(fs, H5S_SELECT_SET, start, NULL, count, NULL);
      }
      ms  = rank ? H5Screate_simple(rank, count, NULL) : H5Screate(H5S_SCALAR);
      err = H5Dread(d, mt, ms, fs, H5P_DEFAULT, buf);
      H5Sclose(ms);
      if (err < 0) {
        snprintf(w->bad, sizeof w->bad, "dataset %s cannot be read (rows %llu..%llu)", name, (unsigned long long)done, (unsigned long long)(done + m));
        break;
      }
      crc = GritCRC32(crc, buf, (size_t)(m * row * es));
      nb += m * row * es;
      for (hsize_t i = 0; i < m * row && (isdbl || isflt); i++) {
        const double v = isdbl ? ((double *)buf)[i] : ((float *)buf)[i];
        if (!isfinite(v)) {
          snprintf(w->bad, sizeof w->bad, "dataset %s holds a non-finite value (%g) at entry %llu", name, v, (unsigned long long)(done * row + i));
          break;
        }
      }
      done += m;
    }
    free(buf);
  }
  if (!w->bad[0]) Append(w, name, crc, nb);
end:
  if (fs >= 0) H5Sclose(fs);
  if (mt >= 0) H5Tclose(mt);
  if (t >= 0) H5Tclose(t);
}

static herr_t LinkCB(hid_t g, const char *name, const H5L_info_t *li, void *data)
{
  Walk *w = (Walk *)data;
  hid_t o;
  (void)li;
  o = H5Oopen(w->fid, name, H5P_DEFAULT);
  if (o < 0) {
    snprintf(w->bad, sizeof w->bad, "object /%s cannot be opened", name);
    return -1;
  }
  snprintf(w->obj, sizeof w->obj, "/%s", name);
  if (H5Iget_type(o) == H5I_DATASET) HashDataset(w, o, w->obj);
  if (!w->bad[0]) {
    hsize_t idx = 0;
    snprintf(w->obj, sizeof w->obj, "/%s", name);
    H5Aiterate2(o, H5_INDEX_NAME, H5_ITER_INC, &idx, AttrCB, w);
  }
  H5Oclose(o);
  return w->bad[0] ? -1 : 0;
}

/* the record of the open file f; NULL and why in bad when an item cannot be read */
static char *Record(hid_t f, char *bad, size_t len)
{
  Walk    w;
  hsize_t idx = 0;
  memset(&w, 0, sizeof w);
  w.fid  = f;
  w.cap  = 4096;
  w.text = (char *)calloc(w.cap, 1);
  snprintf(w.obj, sizeof w.obj, "/");
  H5Aiterate2(f, H5_INDEX_NAME, H5_ITER_INC, &idx, AttrCB, &w);
  if (!w.bad[0]) H5Lvisit(f, H5_INDEX_NAME, H5_ITER_INC, LinkCB, &w);
  if (w.bad[0] || !w.text) {
    snprintf(bad, len, "%s", w.bad[0] ? w.bad : "out of memory");
    free(w.text);
    return NULL;
  }
  return w.text;
}

static int WriteRootString(hid_t f, const char *name, const char *val)
{
  hid_t t = H5Tcopy(H5T_C_S1), sp = H5Screate(H5S_SCALAR), a;
  int   ok;
  H5Tset_size(t, strlen(val) + 1);
  if (H5Aexists(f, name) > 0) H5Adelete(f, name);
  a  = H5Acreate2(f, name, t, sp, H5P_DEFAULT, H5P_DEFAULT);
  ok = a >= 0 && H5Awrite(a, t, val) >= 0;
  if (a >= 0) H5Aclose(a);
  H5Sclose(sp);
  H5Tclose(t);
  return ok;
}

static int ReadRootNumber(hid_t f, const char *name, double *v)
{
  hid_t a;
  int   ok;
  if (H5Aexists(f, name) <= 0) return 0;
  a  = H5Aopen(f, name, H5P_DEFAULT);
  ok = a >= 0 && H5Aread(a, H5T_NATIVE_DOUBLE, v) >= 0;
  if (a >= 0) H5Aclose(a);
  return ok;
}

/* the hidden test faults, planted before the checksums are taken */
static void Plant(hid_t f, const char *fault)
{
  if (!strcmp(fault, "nan_time")) {
    const double nan = NAN;
    hid_t        a   = H5Aopen(f, "time", H5P_DEFAULT);
    if (a >= 0) {
      H5Awrite(a, H5T_NATIVE_DOUBLE, &nan);
      H5Aclose(a);
    }
  } else if (!strcmp(fault, "dup_id")) { /* grain 1 carries id 0 */
    hid_t d = H5Dopen2(f, "/grains/id", H5P_DEFAULT);
    if (d >= 0) {
      hid_t         fs = H5Dget_space(d), ms;
      hsize_t       one = 1, at = 1;
      const double  zero = 0;
      H5Sselect_hyperslab(fs, H5S_SELECT_SET, &at, NULL, &one, NULL);
      ms = H5Screate_simple(1, &one, NULL);
      H5Dwrite(d, H5T_NATIVE_DOUBLE, ms, fs, H5P_DEFAULT, &zero);
      H5Sclose(ms);
      H5Sclose(fs);
      H5Dclose(d);
    }
  }
}

int GritCheckpointSealFile(const char *path, const char *fault, char *why, size_t len)
{
  H5E_auto2_t fn;
  void       *data;
  hid_t       f;
  char       *rec;
  int         ok = 0;
  why[0]        = 0;
  H5Eget_auto2(H5E_DEFAULT, &fn, &data);
  H5Eset_auto2(H5E_DEFAULT, NULL, NULL);
  f = H5Fopen(path, H5F_ACC_RDWR, H5P_DEFAULT);
  if (f < 0) snprintf(why, len, "HDF5 cannot open %s to seal it", path);
  else {
    if (fault && fault[0]) Plant(f, fault);
    rec = Record(f, why, len);
    if (rec) {
      const int one = 1;
      hid_t     sp  = H5Screate(H5S_SCALAR), a;
      ok            = WriteRootString(f, "checksums", rec);
      a             = ok ? H5Acreate2(f, "checkpoint_complete", sizeof(PetscInt) == 8 ? H5T_NATIVE_LLONG : H5T_NATIVE_INT, sp, H5P_DEFAULT, H5P_DEFAULT) : -1;
      if (a >= 0) {
        const long long one8 = 1;
        ok = H5Awrite(a, sizeof(PetscInt) == 8 ? H5T_NATIVE_LLONG : H5T_NATIVE_INT, sizeof(PetscInt) == 8 ? (const void *)&one8 : (const void *)&one) >= 0;
        H5Aclose(a);
      } else ok = 0;
      H5Sclose(sp);
      if (!ok && !why[0]) snprintf(why, len, "HDF5 cannot write the checksums of %s", path);
      free(rec);
    }
    if (H5Fclose(f) < 0 && ok) {
      ok = 0;
      snprintf(why, len, "HDF5 cannot close %s", path);
    }
  }
  H5Eset_auto2(H5E_DEFAULT, fn, data);
  return ok;
}

/* the stored record, "" if absent */
static char *StoredRecord(hid_t f)
{
  hid_t a, t;
  char *buf = NULL;
  if (H5Aexists(f, "checksums") <= 0) return NULL;
  a = H5Aopen(f, "checksums", H5P_DEFAULT);
  t = a >= 0 ? H5Aget_type(a) : -1;
  if (t >= 0 && H5Tget_class(t) == H5T_STRING && !H5Tis_variable_str(t)) {
    buf = (char *)calloc(H5Tget_size(t) + 1, 1);
    if (buf && H5Aread(a, t, buf) < 0) {
      free(buf);
      buf = NULL;
    }
  }
  if (t >= 0) H5Tclose(t);
  if (a >= 0) H5Aclose(a);
  return buf;
}

/* the first line of a that b lacks or has otherwise: its item name */
static void FirstDifference(const char *a, const char *b, char *out, size_t len, const char **how)
{
  const char *p = a, *q = b;
  while (*p && *q) {
    const char *pe = strchr(p, '\n'), *qe = strchr(q, '\n');
    size_t      pn = pe ? (size_t)(pe - p) : strlen(p), qn = qe ? (size_t)(qe - q) : strlen(q);
    if (pn != qn || strncmp(p, q, pn)) {
      const char *sp = memchr(p, ' ', pn), *sq = memchr(q, ' ', qn);
      size_t      np = sp ? (size_t)(sp - p) : pn, nq = sq ? (size_t)(sq - q) : qn;
      snprintf(out, len, "%.*s", (int)np, p);
      *how = (np == nq && !strncmp(p, q, np)) ? "its checksum does not match" : "it is missing or in the wrong place";
      return;
    }
    p += pn + (pe ? 1 : 0);
    q += qn + (qe ? 1 : 0);
  }
  if (*p) {
    const char *sp = strchr(p, ' ');
    snprintf(out, len, "%.*s", (int)(sp ? sp - p : (long)strlen(p)), p);
    *how = "it is missing";
  } else if (*q) {
    const char *sq = strchr(q, ' ');
    snprintf(out, len, "%.*s", (int)(sq ? sq - q : (long)strlen(q)), q);
    *how = "it is not in the checksum record";
  }
}

int GritCheckpointVerifyFile(const char *path, char *why, size_t len)
{
  H5E_auto2_t fn;
  void       *data;
  hid_t       f;
  why[0] = 0;
  H5Eget_auto2(H5E_DEFAULT, &fn, &data);
  H5Eset_auto2(H5E_DEFAULT, NULL, NULL);
  f = H5Fopen(path, H5F_ACC_RDONLY, H5P_DEFAULT);
  if (f < 0) snprintf(why, len, "HDF5 cannot open it (truncated or not HDF5)");
  else {
    double complete = 0, t = 0, step = 0, N = -1;
    char  *stored = NULL, *now = NULL;
    if (H5Aexists(f, "checkpoint_format") <= 0) snprintf(why, len, "it is not a grit checkpoint (no checkpoint_format attribute; snapshots start a run with -init_type file -init_file)");
    else if (!ReadRootNumber(f, "checkpoint_complete", &complete) || complete != 1) snprintf(why, len, "it is incomplete (written by a run that stopped during the write)");
    else if (!(stored = StoredRecord(f))) snprintf(why, len, "it has no checksum record");
    else if ((now = Record(f, why, len))) {
      if (strcmp(stored, now)) {
        char        item[400] = "?";
        const char *how       = "the checksums differ";
        FirstDifference(stored, now, item, sizeof item, &how);
        snprintf(why, len, "%s: %s", item, how);
      } else if (!ReadRootNumber(f, "time", &t) || !isfinite(t) || t < 0) snprintf(why, len, "its time %g is not a finite number >= 0", t);
      else if (!ReadRootNumber(f, "step", &step) || step < 0) snprintf(why, len, "its step %g is negative", step);
      else if (ReadRootNumber(f, "scene_grain_count", &N)) { /* grain k in row k, each once */
        hid_t d = H5Dopen2(f, "/grains/id", H5P_DEFAULT);
        if (d < 0) snprintf(why, len, "it has no dataset /grains/id");
        else {
          hid_t    fs = H5Dget_space(d);
          hssize_t n  = H5Sget_simple_extent_npoints(fs);
          double  *id = n > 0 ? (double *)malloc((size_t)n * sizeof(double)) : NULL;
          if (n != (hssize_t)N) snprintf(why, len, "/grains/id holds %lld entries, -grain_count %g", (long long)n, N);
          else if (!id || H5Dread(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, id) < 0) snprintf(why, len, "/grains/id cannot be read");
          else
            for (hssize_t k = 0; k < n; k++)
              if (id[k] != (double)k) {
                snprintf(why, len, "the grain ids are not 0 .. %lld, each once: row %lld holds id %g", (long long)n - 1, (long long)k, id[k]);
                break;
              }
          free(id);
          H5Sclose(fs);
          H5Dclose(d);
        }
      }
    }
    free(stored);
    free(now);
    H5Fclose(f);
  }
  H5Eset_auto2(H5E_DEFAULT, fn, data);
  return !why[0];
}
