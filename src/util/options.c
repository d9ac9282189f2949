/* Options tables: one table per module (prefix, title, and per option its name, type, default,
 * unit, allowed range and help). From the table come the defaults and the database reads with
 * their range checks (GritOptionsRead), the -help text (GritOptionsHelpText, plain C so that it
 * can be built before PetscInitialize and handed to it as the help string) and docs/options.md
 * (GritOptionsMarkdown). Values are parsed by grit, not by PETSc, so that every bad value -
 * a typo, nan, inf where it means nothing, an integer beyond PetscInt - gets a message naming
 * the option and its allowed range. */
#include "util.h"
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static void *Member(void *obj, const GritOption *o) { return (char *)obj + o->off; }

static int FmtNum(char *b, size_t n, double v)
{
  if (isinf(v)) return snprintf(b, n, "%sinf", v < 0 ? "-" : "");
  return snprintf(b, n, "%g", v);
}

/* "> 0", "[0, 1)", "any", "none, darcy", ... with the unit */
static void RangeText(const GritOption *o, char *buf, size_t len)
{
  char      lo[32], hi[32];
  const int du = o->unit && o->unit[0] && strcmp(o->unit, "-");
  size_t    k  = 0;
  buf[0]       = 0;
  if (o->range) {
    snprintf(buf, len, "%s", o->range);
    return;
  }
  switch (o->type) {
  case GRIT_OPT_BOOL:
    snprintf(buf, len, "true or false");
    return;
  case GRIT_OPT_ENUM:
    for (const char *const *c = o->choices; c && *c; c++) k += (size_t)snprintf(buf + k, k < len ? len - k : 0, "%s%s", c == o->choices ? "" : ", ", *c);
    return;
  case GRIT_OPT_STRING:
    snprintf(buf, len, "a path");
    return;
  default:
    break;
  }
  FmtNum(lo, sizeof lo, o->lo);
  FmtNum(hi, sizeof hi, o->hi);
  if (isinf(o->lo) && isinf(o->hi)) k = (size_t)snprintf(buf, len, "any");
  else if (isinf(o->hi)) k = (size_t)snprintf(buf, len, "%s %s", (o->flags & GRIT_OPT_LO_OPEN) ? ">" : ">=", lo);
  else if (isinf(o->lo)) k = (size_t)snprintf(buf, len, "%s %s", (o->flags & GRIT_OPT_HI_OPEN) ? "<" : "<=", hi);
  else k = (size_t)snprintf(buf, len, "%c%s, %s%c", (o->flags & GRIT_OPT_LO_OPEN) ? '(' : '[', lo, hi, (o->flags & GRIT_OPT_HI_OPEN) ? ')' : ']');
  if (du && k < len) k += (size_t)snprintf(buf + k, len - k, " %s", o->unit);
  if ((o->flags & GRIT_OPT_INF) && k < len) snprintf(buf + k, len - k, ", or inf");
}

PetscErrorCode GritOptionRangeText(const GritOption *o, char *buf, size_t len)
{
  PetscFunctionBeginUser;
  RangeText(o, buf, len);
  PetscFunctionReturn(PETSC_SUCCESS);
}

static void DefaultText(const GritOption *o, char *buf, size_t len)
{
  if (o->sdef) {
    snprintf(buf, len, "%s", o->sdef[0] ? o->sdef : "(none)");
    return;
  }
  switch (o->type) {
  case GRIT_OPT_BOOL:
    snprintf(buf, len, "%s", o->def != 0 ? "true" : "false");
    break;
  case GRIT_OPT_ENUM:
    snprintf(buf, len, "%s", o->choices[(int)o->def]);
    break;
  case GRIT_OPT_INT:
    snprintf(buf, len, "%lld", (long long)o->def);
    break;
  default:
    FmtNum(buf, len, o->def);
  }
}

PetscErrorCode GritOptionDefaultText(const GritOption *o, char *buf, size_t len)
{
  PetscFunctionBeginUser;
  DefaultText(o, buf, len);
  PetscFunctionReturn(PETSC_SUCCESS);
}

static int InRange(const GritOption *o, double v)
{
  if (isinf(v) && (o->flags & GRIT_OPT_INF) && v > 0) return 1;
  if ((o->flags & GRIT_OPT_LO_OPEN) ? !(v > o->lo) : !(v >= o->lo)) return 0;
  if ((o->flags & GRIT_OPT_HI_OPEN) ? !(v < o->hi) : !(v <= o->hi)) return 0;
  return 1;
}

/* the value of a number option: nan is never a value; inf only where the table allows it */
static PetscErrorCode ParseNumber(MPI_Comm comm, const char *prefix, const GritOption *o, const char *s, double *v)
{
  char  range[160];
  char *end;
  PetscFunctionBeginUser;
  RangeText(o, range, sizeof range);
  PetscCheck(s[0], comm, PETSC_ERR_ARG_WRONG, "Option -%s%s needs a value: allowed %s", prefix, o->name + 1, range);
  *v = strtod(s, &end);
  while (*end == ' ') end++;
  PetscCheck(end != s && *end == 0 && !isnan(*v), comm, PETSC_ERR_ARG_WRONG, "Option -%s%s = %s is not a number: allowed %s", prefix, o->name + 1, s, range);
  PetscCheck(!isinf(*v) || (o->flags & GRIT_OPT_INF), comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -%s%s = %s is out of range: allowed %s (a finite number)", prefix, o->name + 1, s, range);
  if (o->type == GRIT_OPT_INT) {
    PetscCheck(*v == floor(*v), comm, PETSC_ERR_ARG_WRONG, "Option -%s%s = %s is not an integer: allowed %s", prefix, o->name + 1, s, range);
    PetscCheck(*v >= (double)PETSC_MIN_INT && *v <= (double)PETSC_MAX_INT, comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -%s%s = %s is out of range: allowed %s (and at most %lld, the largest PetscInt)", prefix, o->name + 1, s, range, (long long)PETSC_MAX_INT);
  }
  PetscCheck((o->flags & GRIT_OPT_NOCHECK) || InRange(o, *v), comm, PETSC_ERR_ARG_OUTOFRANGE, "Option -%s%s = %s is out of range: allowed %s", prefix, o->name + 1, s, range);
  PetscFunctionReturn(PETSC_SUCCESS);
}

static PetscErrorCode ReadOption(MPI_Comm comm, const GritOptionTable *t, const GritOption *o, void *obj)
{
  void     *m = Member(obj, o);
  PetscBool set;
  PetscFunctionBeginUser;
  switch (o->type) {
  case GRIT_OPT_REAL:
  case GRIT_OPT_INT: {
    char   s[256];
    double v = o->def;
    PetscCall(PetscOptionsGetString(NULL, t->prefix, o->name, s, sizeof s, &set));
    if (set) PetscCall(ParseNumber(comm, t->prefix, o, s, &v));
    if (o->type == GRIT_OPT_REAL) *(PetscReal *)m = (PetscReal)v;
    else *(PetscInt *)m = (PetscInt)v;
  } break;
  case GRIT_OPT_BOOL: {
    PetscBool b = o->def != 0 ? PETSC_TRUE : PETSC_FALSE;
    PetscCall(PetscOptionsGetBool(NULL, t->prefix, o->name, &b, &set));
    *(PetscBool *)m = b;
  } break;
  case GRIT_OPT_ENUM: {
    PetscInt n = 0, k = (PetscInt)o->def;
    char     s[256];
    while (o->choices[n]) n++;
    PetscCall(PetscOptionsGetString(NULL, t->prefix, o->name, s, sizeof s, &set));
    if (set) {
      char range[160];
      RangeText(o, range, sizeof range);
      for (k = 0; k < n; k++) {
        PetscBool eq;
        PetscCall(PetscStrcasecmp(s, o->choices[k], &eq));
        if (eq) break;
      }
      PetscCheck(k < n, comm, PETSC_ERR_ARG_WRONG, "Option -%s%s = %s is not one of the choices: allowed %s", t->prefix, o->name + 1, s, range);
    }
    *(PetscInt *)m = k;
  } break;
  case GRIT_OPT_STRING: {
    char *dst = (char *)m;
    if (o->sdef) PetscCall(PetscStrncpy(dst, o->sdef, o->len));
    else if (o->len) dst[0] = 0;
    PetscCall(PetscOptionsGetString(NULL, t->prefix, o->name, dst, o->len, &set));
  } break;
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritOptionsRead(MPI_Comm comm, const GritOptionTable *t, void *obj)
{
  PetscFunctionBeginUser;
  for (PetscInt k = 0; k < t->n; k++)
    if (!(t->opts[k].flags & GRIT_OPT_STAGED)) PetscCall(ReadOption(comm, t, &t->opts[k], obj));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritOptionsReadOne(MPI_Comm comm, const GritOptionTable *t, const char *name, void *obj)
{
  PetscFunctionBeginUser;
  for (PetscInt k = 0; k < t->n; k++) {
    PetscBool eq;
    PetscCall(PetscStrcmp(t->opts[k].name, name, &eq));
    if (eq) {
      PetscCall(ReadOption(comm, t, &t->opts[k], obj));
      PetscFunctionReturn(PETSC_SUCCESS);
    }
  }
  SETERRQ(comm, PETSC_ERR_PLIB, "Option table -%s has no entry %s", t->prefix, name);
}

/* -help: grit's options, grouped by table; plain C, usable before PetscInitialize */
size_t GritOptionsHelpText(const GritOptionTable *const *tabs, PetscInt ntab, char *buf, size_t len)
{
  size_t k = 0;
#define OUT(...) (k += (size_t)snprintf(buf + (k < len ? k : len), k < len ? len - k : 0, __VA_ARGS__))
  for (PetscInt t = 0; t < ntab; t++) {
    const GritOptionTable *T = tabs[t];
    OUT("\n%s (-%s):\n", T->title, T->prefix);
    if (T->note) OUT("  %s\n", T->note);
    for (PetscInt i = 0; i < T->n; i++) {
      const GritOption *o = &T->opts[i];
      char              d[96], r[160], name[96];
      if (o->flags & GRIT_OPT_HIDDEN) continue;
      DefaultText(o, d, sizeof d);
      RangeText(o, r, sizeof r);
      snprintf(name, sizeof name, "-%s%s", T->prefix, o->name + 1);
      OUT("  %-30s %s%s%s%s. Default %s; allowed %s\n", name, o->help, o->unit && o->unit[0] && strcmp(o->unit, "-") ? " (" : "", o->unit && o->unit[0] && strcmp(o->unit, "-") ? o->unit : "", o->unit && o->unit[0] && strcmp(o->unit, "-") ? ")" : "", d, r);
    }
  }
#undef OUT
  return k;
}

PetscErrorCode GritOptionsMarkdown(const GritOptionTable *const *tabs, PetscInt ntab, FILE *f)
{
  PetscFunctionBeginUser;
  for (PetscInt t = 0; t < ntab; t++) {
    const GritOptionTable *T = tabs[t];
    fprintf(f, "\n## %s (`-%s`)\n\n", T->title, T->prefix);
    if (T->note) fprintf(f, "%s\n\n", T->note);
    fprintf(f, "| option | default | meaning (unit) | allowed |\n|---|---|---|---|\n");
    for (PetscInt i = 0; i < T->n; i++) {
      const GritOption *o = &T->opts[i];
      char              d[96], r[160];
      if (o->flags & GRIT_OPT_HIDDEN) continue;
      DefaultText(o, d, sizeof d);
      RangeText(o, r, sizeof r);
      fprintf(f, "| `-%s%s` | %s | %s (%s) | %s |\n", T->prefix, o->name + 1, d, o->help, o->unit && o->unit[0] ? o->unit : "-", r);
    }
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* ---- option values grit inserts itself (solver defaults) ---- */
#define GRIT_MAX_DEFAULTS 64
static char     DefaultNames[GRIT_MAX_DEFAULTS][128];
static PetscInt NDefaults = 0;

PetscErrorCode GritOptionsSetDefault(const char *name, const char *value)
{
  PetscBool set;
  PetscFunctionBeginUser;
  PetscCall(PetscOptionsHasName(NULL, NULL, name, &set));
  if (set) PetscFunctionReturn(PETSC_SUCCESS); /* the user's value (or ours from before) stands */
  PetscCheck(NDefaults < GRIT_MAX_DEFAULTS, PETSC_COMM_SELF, PETSC_ERR_PLIB, "Too many solver defaults");
  PetscCall(PetscStrncpy(DefaultNames[NDefaults++], name, sizeof DefaultNames[0]));
  PetscCall(PetscOptionsSetValue(NULL, name, value));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscBool GritOptionsIsDefault(const char *name)
{
  for (PetscInt k = 0; k < NDefaults; k++) {
    const char *d = DefaultNames[k] + (DefaultNames[k][0] == '-');
    if (!strcmp(d, name + (name[0] == '-'))) return PETSC_TRUE;
  }
  return PETSC_FALSE;
}

PetscErrorCode GritOptionsClearDefaults(void)
{
  PetscFunctionBeginUser;
  for (PetscInt k = 0; k < NDefaults; k++) PetscCall(PetscOptionsClearValue(NULL, DefaultNames[k]));
  NDefaults = 0;
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* ---- the unused-option checks ---- */
static int Strictness = -1; /* GritStrictness once captured; -1: read -options_left from the database */

PetscErrorCode GritOptionsCaptureStrictness(void)
{
  PetscBool set, val = PETSC_TRUE;
  char      s[16];
  PetscFunctionBeginUser;
  PetscCall(PetscOptionsGetString(NULL, NULL, "-options_left", s, sizeof s, &set));
  if (set && s[0]) PetscCall(PetscOptionsGetBool(NULL, NULL, "-options_left", &val, NULL));
  Strictness = !set ? GRIT_STRICT_SOLVERS : val ? GRIT_STRICT_ALL : GRIT_STRICT_OFF;
  /* grit checks the options itself: PETSc's own list would follow every error (its traceback
     prints it) and a successful -grit_check, and name options grit already named */
  PetscCall(PetscOptionsClearValue(NULL, "-options_left"));
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritOptionsGetStrictness(GritStrictness *st)
{
  PetscFunctionBeginUser;
  if (Strictness < 0) { /* not captured (the tests): -options_left as PETSc reads it */
    PetscBool set, val = PETSC_TRUE;
    PetscCall(PetscOptionsGetBool(NULL, NULL, "-options_left", &val, &set));
    *st = !set ? GRIT_STRICT_SOLVERS : val ? GRIT_STRICT_ALL : GRIT_STRICT_OFF;
  } else *st = (GritStrictness)Strictness;
  PetscFunctionReturn(PETSC_SUCCESS);
}

PetscErrorCode GritOptionsStrict(PetscBool *strict)
{
  GritStrictness st = GRIT_STRICT_SOLVERS;
  PetscFunctionBeginUser;
  PetscCall(GritOptionsGetStrictness(&st));
  *strict = (PetscBool)(st == GRIT_STRICT_ALL);
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* edit distance of two option names (a typo's distance to the name meant), capped */
static int Distance(const char *a, const char *b)
{
  int       d[64][64];
  const int n = (int)PetscMin(strlen(a), 63), m = (int)PetscMin(strlen(b), 63);
  for (int i = 0; i <= n; i++) d[i][0] = i;
  for (int j = 0; j <= m; j++) d[0][j] = j;
  for (int i = 1; i <= n; i++)
    for (int j = 1; j <= m; j++) {
      int v = d[i - 1][j - 1] + (a[i - 1] != b[j - 1]);
      v     = PetscMin(v, d[i - 1][j] + 1);
      v     = PetscMin(v, d[i][j - 1] + 1);
      if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1]) v = PetscMin(v, d[i - 2][j - 2] + 1); /* transposition */
      d[i][j] = v;
    }
  return d[n][m];
}

PetscErrorCode GritOptionsCheckDeclared(MPI_Comm comm, const GritOptionTable *const *tabs, PetscInt ntab, const char *const *skip, PetscInt nskip)
{
  PetscInt n;
  char   **names, **values;
  PetscFunctionBeginUser;
  PetscCall(PetscOptionsLeftGet(NULL, &n, &names, &values));
  for (PetscInt i = 0; i < n; i++) {
    const GritOptionTable *T = NULL;
    PetscBool              declared = PETSC_FALSE;
    for (PetscInt t = 0; t < ntab && !T; t++) {
      PetscBool solver = PETSC_FALSE;
      for (PetscInt k = 0; k < nskip; k++) solver = (PetscBool)(solver || !strcmp(tabs[t]->prefix, skip[k]));
      if (!solver && !strncmp(names[i], tabs[t]->prefix, strlen(tabs[t]->prefix))) T = tabs[t];
    }
    if (!T) continue;
    for (PetscInt k = 0; k < T->n && !declared; k++) declared = (PetscBool)!strcmp(names[i] + strlen(T->prefix), T->opts[k].name + 1);
    if (declared) continue; /* a staged option, read later by its object */
    {
      char        msg[512], best[96] = "";
      int         bd = 3; /* suggest a name at most 2 edits away */
      for (PetscInt t = 0; t < ntab; t++)
        for (PetscInt k = 0; k < tabs[t]->n; k++) {
          char full[96];
          int  dd;
          if (tabs[t]->opts[k].flags & GRIT_OPT_HIDDEN) continue;
          snprintf(full, sizeof full, "%s%s", tabs[t]->prefix, tabs[t]->opts[k].name + 1);
          dd = Distance(names[i], full);
          if (dd < bd) {
            bd = dd;
            snprintf(best, sizeof best, "%s", full);
          }
        }
      PetscCall(PetscSNPrintf(msg, sizeof msg, "Unknown option -%s: grit has no option of that name under -%s%s%s%s (-help grit lists them)", names[i], T->prefix, best[0] ? "; did you mean -" : "", best, best[0] ? "?" : ""));
      PetscCall(PetscOptionsLeftRestore(NULL, &n, &names, &values));
      SETERRQ(comm, PETSC_ERR_ARG_WRONG, "%s", msg);
    }
  }
  PetscCall(PetscOptionsLeftRestore(NULL, &n, &names, &values));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* PETSc reads these only at the end of a solve (views, reasons) or of an assembly */
static PetscBool ReadLazily(const char *name)
{
  static const char *const sfx[] = {"_converged_reason", "_view", "_view_pre", "_view_solution", "_view_rhs", "_view_mat", "_view_pmat", "_view_final_residual", "_view_eigenvalues", "_view_eigenvalues_explicit", "_view_singularvalues", "_view_mat_explicit", "_view_preconditioned_operator_explicit", "_test_local_min", "_compare_explicit", "_compare_explicit_draw", "_compare_explicit_draw_contour", "_compare_operator", "_converged_rate"};
  const size_t             n     = strlen(name);
  for (size_t k = 0; k < sizeof sfx / sizeof sfx[0]; k++) {
    const size_t m = strlen(sfx[k]);
    if (n > m && !strcmp(name + n - m, sfx[k])) return PETSC_TRUE;
  }
  return PETSC_FALSE;
}

PetscErrorCode GritOptionsCheckUnused(MPI_Comm comm, const char *const *only, PetscInt nonly, const char *const *quiet, PetscInt nquiet, const char *why, PetscBool lazy_ok)
{
  /* read by PETSc itself at finalize */
  static const char *const late[] = {"log_view", "options_left", "malloc_dump", "malloc_debug", "memory_view", "log_view_memory", "help"};
  PetscBool                noted  = PETSC_FALSE;
  PetscInt                 n;
  char                   **names, **values;
  PetscFunctionBeginUser;
  PetscCall(PetscOptionsLeftGet(NULL, &n, &names, &values));
  for (PetscInt i = 0; i < n; i++) {
    PetscBool skip = GritOptionsIsDefault(names[i]), off = PETSC_FALSE;
    for (size_t k = 0; k < sizeof late / sizeof late[0]; k++) skip = (PetscBool)(skip || !strcmp(names[i], late[k]) || !strncmp(names[i], "log_view", 8));
    if (!skip && only) {
      PetscBool mine = PETSC_FALSE;
      for (PetscInt k = 0; k < nonly; k++) mine = (PetscBool)(mine || !strncmp(names[i], only[k], strlen(only[k])));
      skip = (PetscBool)!mine;
    }
    for (PetscInt k = 0; k < nquiet && !skip; k++) off = (PetscBool)(off || !strncmp(names[i], quiet[k], strlen(quiet[k])));
    if (skip) continue;
    if (off) { /* a solver option of a physics this run switched off: not a typo */
      if (!noted) PetscCall(PetscPrintf(comm, "grit: note: options for a solver this run does not use are ignored (%s): -%s ...\n", why ? why : "switched off", names[i]));
      noted = PETSC_TRUE;
      continue;
    }
    if (lazy_ok && ReadLazily(names[i])) continue; /* checked again after the first solve */
    {
      char msg[512];
      PetscCall(PetscSNPrintf(msg, sizeof(msg), "Unknown or unused option -%s%s%s (check its spelling; -help lists every option)", names[i], values[i] ? " " : "", values[i] ? values[i] : ""));
      PetscCall(PetscOptionsLeftRestore(NULL, &n, &names, &values));
      SETERRQ(comm, PETSC_ERR_ARG_WRONG, "%s", msg);
    }
  }
  PetscCall(PetscOptionsLeftRestore(NULL, &n, &names, &values));
  PetscFunctionReturn(PETSC_SUCCESS);
}

/* an option name, not a negative number */
static PetscBool IsOptionName(const char *a) { return (PetscBool)(a[0] == '-' && a[1] && !(a[1] >= '0' && a[1] <= '9') && a[1] != '.'); }

/* the value of option key in options file path (its last setting), if it sets it: *found */
static void FileSetting(const char *path, const char *key, char *val, size_t len, PetscBool *found)
{
  FILE *f = fopen(path, "r");
  char  line[4096];
  *found = PETSC_FALSE;
  if (!f) return;
  while (fgets(line, sizeof line, f)) {
    char *hash = strchr(line, '#'), *tok, *save = NULL;
    if (hash) *hash = 0;
    for (tok = strtok_r(line, " \t\r\n", &save); tok; tok = strtok_r(NULL, " \t\r\n", &save)) {
      if (!IsOptionName(tok) || strcmp(tok, key)) continue;
      tok = strtok_r(NULL, " \t\r\n", &save);
      snprintf(val, len, "%s", tok && !IsOptionName(tok) ? tok : "(no value)");
      *found = PETSC_TRUE;
      if (!tok) break;
    }
  }
  fclose(f);
}

PetscErrorCode GritOptionsWarnShadowed(MPI_Comm comm, int argc, char **argv)
{
  PetscMPIInt rank;
  PetscFunctionBeginUser;
  PetscCallMPI(MPI_Comm_rank(comm, &rank));
  if (rank) PetscFunctionReturn(PETSC_SUCCESS);
  for (int i = 1; i + 1 < argc; i++) {
    if (strcmp(argv[i], "-options_file")) continue;
    for (int k = 1; k < i; k++) {
      char      val[256];
      PetscBool found;
      if (!IsOptionName(argv[k]) || !strcmp(argv[k], "-options_file")) continue;
      FileSetting(argv[i + 1], argv[k], val, sizeof val, &found);
      if (found) {
        const char *mine = k + 1 < argc && !IsOptionName(argv[k + 1]) ? argv[k + 1] : "(no value)";
        if (strcmp(mine, val))
          PetscCall(PetscPrintf(PETSC_COMM_SELF, "grit: warning: %s %s comes before -options_file %s, which sets %s %s: the file's value is the one used (the later setting wins; put overrides after -options_file)\n", argv[k], mine, argv[i + 1], argv[k], val));
      }
    }
  }
  PetscFunctionReturn(PETSC_SUCCESS);
}
