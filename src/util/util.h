/* util: what every layer of grit uses and that knows nothing of grains or fluids.
 *
 *   options tables   one table per module declares each option's name, type, default, unit,
 *                    allowed range and help; GritOptionsRead() sets the defaults, reads the
 *                    database and checks the ranges; the same tables print -help and
 *                    docs/options.md (util/options.c)
 *   error record     an error handler that keeps the first message of an error (util/error.c)
 *   file system      mkdir -p, free space, "is this directory writable and roomy", fsync,
 *                    atomic rename (util/fs.c)
 *   hash             counter-based random numbers of (seed, stream, id) (util/hash.c)
 */
#pragma once
#include <petscsys.h>
#include "compat.h"

#define GRIT_VERSION_STRING "0.2.0"

/* ------------------------------------------------------------------ */
/* Options tables                                                       */
typedef enum { GRIT_OPT_REAL, GRIT_OPT_INT, GRIT_OPT_BOOL, GRIT_OPT_STRING, GRIT_OPT_ENUM } GritOptType;

enum {
  GRIT_OPT_LO_OPEN = 1,  /* lo itself is not allowed */
  GRIT_OPT_HI_OPEN = 2,  /* hi itself is not allowed */
  GRIT_OPT_INF     = 4,  /* REAL: "inf" is allowed (e.g. an infinite bulk modulus) */
  GRIT_OPT_HIDDEN  = 8,  /* test options: read and checked, not listed */
  GRIT_OPT_NOCHECK = 16, /* the range is a rule between options, checked by the module (range text only) */
  GRIT_OPT_STAGED  = 32  /* read later than the table, by the object it belongs to (listed, not read) */
};

typedef struct {
  const char        *name;    /* "-width": the option is -<prefix>width */
  GritOptType        type;
  size_t             off;     /* offsetof(struct, member) */
  size_t             len;     /* STRING: size of the char array */
  double             def;     /* default of REAL, INT, BOOL (0/1), ENUM (index) */
  const char        *sdef;    /* STRING: the default; others: how a derived default is shown (NULL: def) */
  double             lo, hi;  /* allowed range, closed unless the flags say otherwise */
  unsigned           flags;
  const char        *unit;    /* "m", "kg/m^3", "-" (dimensionless), "steps" */
  const char        *help;
  const char *const *choices; /* ENUM: NULL-terminated names */
  const char        *range;   /* allowed values in words, where lo/hi cannot say it; NULL: from lo/hi */
} GritOption;

typedef struct {
  const char       *prefix; /* "cell_" */
  const char       *title;  /* section title of -help and docs/options.md */
  const GritOption *opts;
  PetscInt          n;
  const char       *note;   /* a line under the title (e.g. the PETSc options that share the prefix), or NULL */
} GritOptionTable;

#define GRIT_NOPTS(a) ((PetscInt)(sizeof(a) / sizeof((a)[0])))

PetscErrorCode GritOptionsRead(MPI_Comm, const GritOptionTable *, void *obj);
PetscErrorCode GritOptionsReadOne(MPI_Comm, const GritOptionTable *, const char *name, void *obj); /* a GRIT_OPT_STAGED entry */
PetscErrorCode GritOptionRangeText(const GritOption *, char *buf, size_t len);
PetscErrorCode GritOptionDefaultText(const GritOption *, char *buf, size_t len);
size_t         GritOptionsHelpText(const GritOptionTable *const *, PetscInt ntab, char *buf, size_t len); /* plain C: usable before PetscInitialize */
PetscErrorCode GritOptionsMarkdown(const GritOptionTable *const *, PetscInt ntab, FILE *f);
/* an option value grit sets itself (a solver default); cleared again by GritOptionsClearDefaults, so
   that neither -options_left nor grit's own check calls it unused */
PetscErrorCode GritOptionsSetDefault(const char *name, const char *value);
PetscErrorCode GritOptionsClearDefaults(void);
PetscBool      GritOptionsIsDefault(const char *name);
/* How strictly unused options are errors: -options_left no: off (only undeclared names under
   grit's own prefixes, always); not given: also the solvers' options; -options_left: every option */
typedef enum { GRIT_STRICT_OFF, GRIT_STRICT_SOLVERS, GRIT_STRICT_ALL } GritStrictness;
/* main, after PetscInitialize: read -options_left and take it out of the database (grit checks the
   options itself; PETSc would list them again after every error and a successful check) */
PetscErrorCode GritOptionsCaptureStrictness(void);
/* main: an option on the command line before an -options_file that sets it too is overridden by
   the file (PETSc: the later one wins); a warning names both values (rank 0 reads the files) */
PetscErrorCode GritOptionsWarnShadowed(MPI_Comm, int argc, char **argv);
PetscErrorCode GritOptionsGetStrictness(GritStrictness *);
PetscErrorCode GritOptionsStrict(PetscBool *strict); /* GRIT_STRICT_ALL */
/* an option under the prefix of one of the tables (except those in skip[], the solvers' prefixes
   shared with PETSc) that the table does not declare is an error naming it and the nearest name */
PetscErrorCode GritOptionsCheckDeclared(MPI_Comm, const GritOptionTable *const *, PetscInt ntab, const char *const *skip, PetscInt nskip);
/* every option left unused whose name starts with one of the prefixes only[] (NULL: any option)
   is an error naming it, except those under quiet[] (the solvers of a physics the run switched
   off: a note, why) and, with lazy_ok, those PETSc reads only at the end of a solve */
PetscErrorCode GritOptionsCheckUnused(MPI_Comm, const char *const *only, PetscInt nonly, const char *const *quiet, PetscInt nquiet, const char *why, PetscBool lazy_ok);

/* ------------------------------------------------------------------ */
/* Error record: an error handler that keeps the first message of an error */
typedef struct {
  char           msg[1024];
  PetscErrorCode code;
  PetscBool      self; /* raised on one rank only (a communicator of size 1 inside a parallel run) */
} GritErrRecord;
PetscErrorCode GritErrRecordInit(GritErrRecord *);
PetscErrorCode GritRecordErrorHandler(MPI_Comm, int, const char *, const char *, PetscErrorCode, PetscErrorType, const char *, void *);
/* PETSc's traceback without its list of unused options (main installs it) */
PetscErrorCode GritQuietErrorHandler(MPI_Comm, int, const char *, const char *, PetscErrorCode, PetscErrorType, const char *, void *);

/* ------------------------------------------------------------------ */
/* File system */
PetscErrorCode GritMkdirP(const char *dir);                        /* on the calling rank */
PetscErrorCode GritFreeBytes(const char *dir, PetscLogDouble *bytes); /* -1 if unknown */
/* collective: create dir, prove it writable, refuse it (naming the option) if it has less than
   need bytes free; *freeb (may be NULL) the free bytes (-1: unknown) */
PetscErrorCode GritDirPrepare(MPI_Comm, const char *dir, const char *option, PetscLogDouble need, const char *what, PetscLogDouble *freeb);
void           GritSyncPath(const char *path); /* fsync a file or directory, best effort */
/* as GritDirPrepare, but creates nothing: an existing dir writable, else its nearest existing
   parent (where it would be made) writable; the free space there */
PetscErrorCode GritDirCheck(MPI_Comm, const char *dir, const char *option, PetscLogDouble need, const char *what, PetscLogDouble *freeb);

/* A lock on a directory for the life of the process (rank 0; the kernel releases it at any exit,
   a crash included): a second holder is refused, naming the holder - pid, host, start time and
   what (written into the lock file). test_only: refuse if held, lock nothing, create nothing. */
typedef struct {
  int  fd;
  char path[PETSC_MAX_PATH_LEN];
} GritDirLockHandle;
PetscErrorCode GritDirLock(MPI_Comm, const char *dir, const char *option, const char *what, PetscBool test_only, GritDirLockHandle *);
PetscErrorCode GritDirUnlock(GritDirLockHandle *);

/* ------------------------------------------------------------------ */
/* Memory: need (bytes on this rank) against what its host has for all its ranks; refused, naming
   the host and what (the largest parts), when it is more; *avail the host's available bytes (-1: unknown) */
PetscErrorCode GritMemoryCheck(MPI_Comm, PetscLogDouble need, const char *what, PetscLogDouble *avail);

/* ------------------------------------------------------------------ */
/* Counter-based random numbers: uniform in [0,1) from (seed, stream, id), rank-independent */
PetscReal GritHashUniform(PetscInt seed, PetscInt stream, PetscInt id);
/* CRC-32 as zlib's crc32 (0 to start) */
unsigned int GritCRC32(unsigned int crc, const void *buf, size_t n);

/* ------------------------------------------------------------------ */
/* Module state for checkpoints: each module states what a restart must not change (its
 * fingerprint) and saves/loads its own state; io/checkpoint.c only walks the list. */
typedef struct {
  const char *key;   /* attribute name */
  const char *label; /* what the user set, as -help spells it */
  PetscReal   v;
} GritSceneItem;

#define GRIT_FINGERPRINT_MAX 96
typedef struct {
  PetscInt      n;
  GritSceneItem it[GRIT_FINGERPRINT_MAX];
} GritFingerprint;

PetscErrorCode GritFingerprintAdd(GritFingerprint *, const char *key, const char *label, PetscReal v);

typedef struct {
  const char *name;                                    /* the module's group in the checkpoint */
  PetscErrorCode (*fingerprint)(void *, GritFingerprint *);
  PetscErrorCode (*save)(void *, PetscViewer);           /* collective; HDF5 viewer open for writing (NULL: nothing to save) */
  PetscErrorCode (*load)(void *, PetscViewer);           /* collective; the state exactly as saved (NULL: nothing) */
  void *ctx;
} GritStateModule;
PetscErrorCode GritStateModuleSet(GritStateModule *, const char *name, PetscErrorCode (*fingerprint)(void *, GritFingerprint *), PetscErrorCode (*save)(void *, PetscViewer), PetscErrorCode (*load)(void *, PetscViewer), void *ctx);
