#include <ctype.h>
#include <math.h>
#include "read.h"

/* The options database's side of the key table: every key is read as a string and parsed
   strictly, so a refusal names the key, the value and the limit (DESIGN.md 4a). */

static void OptionName(const char *key, char *opt, size_t len)
{
  size_t k = 0;

  opt[k++] = '-';
  for (const char *s = key; *s && k + 1 < len; s++) opt[k++] = *s == '.' ? '_' : *s;
  opt[k] = 0;
}

PetscErrorCode OptionString(const char *key, char *val, size_t len, PetscBool *set)
{
  char opt[256];

  PetscFunctionBeginUser;
  OptionName(key, opt, sizeof(opt));
  val[0] = 0;
  PetscCall(PetscOptionsGetString(NULL, NULL, opt, val, len, set));
  PetscFunctionReturn(0);
}

/* Any option whose name starts with prefix (a section the case gives). */
PetscErrorCode OptionHasSection(const char *prefix, PetscBool *has)
{
  PetscInt n;
  char   **names, **values;
  size_t   len = strlen(prefix);

  PetscFunctionBeginUser;
  *has = PETSC_FALSE;
  PetscCall(PetscOptionsLeftGet(NULL, &n, &names, &values));
  for (PetscInt i = 0; i < n; i++)
    if (!strncmp(names[i], prefix, len)) *has = PETSC_TRUE;
  PetscCall(PetscOptionsLeftRestore(NULL, &n, &names, &values));
  PetscFunctionReturn(0);
}

PetscBool ParseReal(const char *s, PetscReal *v)
{
  char  *end;
  double d;

  while (isspace((unsigned char)*s)) s++;
  if (!*s) return PETSC_FALSE;
  d = strtod(s, &end);
  while (isspace((unsigned char)*end)) end++;
  if (*end || !isfinite(d)) return PETSC_FALSE;
  *v = d;
  return PETSC_TRUE;
}

/* "key: missing; give it in UNIT (help)", or the names of a choice. */
static void Missing(Case *c, const CaseKey *k)
{
  char list[256] = "";

  if (k->type == KEY_CHOICE) {
    size_t n = 0;
    for (PetscInt i = 0; i < KeyChoiceCount(k) && n < sizeof(list); i++) n += (size_t)snprintf(list + n, sizeof(list) - n, "%s%s", i ? " | " : "", k->choices[i]);
    CaseError(c, "%s: missing; give one of %s", k->name, list);
  } else if (!k->unit[0] || !strcmp(k->unit, "1")) CaseError(c, "%s: missing; give it (%s)", k->name, k->help);
  else CaseError(c, "%s: missing; give it in %s (%s)", k->name, k->unit, k->help);
}

static void OutOfRange(Case *c, const CaseKey *k, const char *value)
{
  char limit[256];

  KeyLimitText(k, limit, sizeof(limit));
  CaseError(c, "%s = %s: %s", k->name, value, limit);
}

PetscErrorCode KeyReadReal(Case *c, const CaseKey *k, PetscReal *v, PetscBool *set)
{
  char      s[256];
  PetscBool given;

  PetscFunctionBeginUser;
  *v = k->given == KEY_REQUIRED ? NAN : k->def;
  PetscCall(OptionString(k->name, s, sizeof(s), &given));
  if (!given && k->given == KEY_REQUIRED) Missing(c, k);
  else if (given && !ParseReal(s, v)) {
    CaseError(c, "%s = %s: %s", k->name, s, strstr(s, "inf") || strstr(s, "nan") || strstr(s, "Inf") || strstr(s, "NaN") ? "not a finite number" : "not a number");
    *v    = NAN; // reported once: the checks after pass over NaN
    given = PETSC_FALSE;
  } else if (given && !KeyWithin(k, *v)) {
    char value[64];
    snprintf(value, sizeof(value), "%g", (double)*v);
    OutOfRange(c, k, value);
  }
  if (set) *set = given;
  PetscFunctionReturn(0);
}

PetscErrorCode KeyReadInt(Case *c, const CaseKey *k, PetscInt *v, PetscBool *set)
{
  char      s[256];
  PetscBool given;
  PetscReal r;

  PetscFunctionBeginUser;
  *v = (PetscInt)k->def;
  PetscCall(OptionString(k->name, s, sizeof(s), &given));
  if (!given && k->given == KEY_REQUIRED) Missing(c, k);
  else if (given && (!ParseReal(s, &r) || r != floor(r))) {
    CaseError(c, "%s = %s: not a whole number", k->name, s);
    given = PETSC_FALSE;
  } else if (given && (r > PETSC_MAX_INT || r < PETSC_MIN_INT)) {
    CaseError(c, "%s = %s: beyond the whole numbers PETSc's PetscInt (%d bits) holds, %d to %d", k->name, s, (int)(8 * sizeof(PetscInt)), PETSC_MIN_INT, PETSC_MAX_INT);
    given = PETSC_FALSE;
  } else if (given) {
    char value[64];
    *v = (PetscInt)r;
    snprintf(value, sizeof(value), "%" PetscInt_FMT, *v);
    if (!KeyWithin(k, r)) OutOfRange(c, k, value);
  }
  if (set) *set = given;
  PetscFunctionReturn(0);
}

/* A choice's index in *v; a bool takes false | true | no | yes | 0 | 1. */
PetscErrorCode KeyReadChoice(Case *c, const CaseKey *k, PetscInt *v, PetscBool *set)
{
  static const char *const bools[] = {"false", "true", "no", "yes", "0", "1", NULL};
  const char *const       *names   = k->type == KEY_BOOL ? bools : k->choices;
  char                     s[256], list[256] = "";
  PetscBool                given;

  PetscFunctionBeginUser;
  *v = 0;
  if (k->type == KEY_BOOL) *v = k->def ? 1 : 0;
  else
    for (PetscInt i = 0; k->def_text && names[i]; i++)
      if (!strcmp(k->def_text, names[i])) *v = i;
  PetscCall(OptionString(k->name, s, sizeof(s), &given));
  if (set) *set = given;
  if (!given) {
    if (k->given == KEY_REQUIRED) Missing(c, k);
    PetscFunctionReturn(0);
  }
  for (PetscInt i = 0; names[i]; i++) {
    if (!strcmp(s, names[i])) {
      *v = k->type == KEY_BOOL ? i % 2 : i;
      PetscFunctionReturn(0);
    }
    PetscCall(PetscStrlcat(list, i ? " | " : "", sizeof(list)));
    PetscCall(PetscStrlcat(list, names[i], sizeof(list)));
  }
  CaseError(c, "%s = %s: not one of %s", k->name, s, list);
  if (set) *set = PETSC_FALSE;
  PetscFunctionReturn(0);
}

PetscErrorCode KeyReadReals(Case *c, const CaseKey *k, PetscInt *n, PetscReal **v, PetscBool *given)
{
  char        opt[256], *s, *tok, *save = NULL;
  const char *val;
  PetscBool   set;
  size_t      len;
  PetscInt    m = 0;

  PetscFunctionBeginUser;
  *n = 0;
  *v = NULL;
  OptionName(k->name, opt, sizeof(opt));
  PetscCall(PetscOptionsFindPair(NULL, NULL, opt, &val, &set));
  if (given) *given = set;
  if (!set || !val) PetscFunctionReturn(0);
  PetscCall(PetscStrlen(val, &len));
  PetscCall(PetscMalloc1(len + 2, &s));
  PetscCall(PetscOptionsGetString(NULL, NULL, opt, s, len + 2, &set)); // marks the key used
  for (size_t i = 0; i < len; i++) m += s[i] == ',';
  PetscCall(PetscMalloc1(m + 1, v));
  m = 0;
  for (tok = strtok_r(s, ",[] ", &save); tok; tok = strtok_r(NULL, ",[] ", &save)) {
    if (!ParseReal(tok, &(*v)[m])) {
      CaseError(c, "%s: item %" PetscInt_FMT " = %s: not a number", k->name, m + 1, tok);
      break;
    }
    m++;
  }
  *n = m;
  if (!m) PetscCall(PetscFree(*v));
  PetscCall(PetscFree(s));
  PetscFunctionReturn(0);
}

/* A fixed-length list into the member (particles.gravity), its items within the row's limits. */
static PetscErrorCode ReadFixedReals(Case *c, const CaseKey *k, PetscReal *member)
{
  const PetscInt want = (PetscInt)(k->size / sizeof(PetscReal));
  PetscReal     *list;
  PetscInt       n;
  PetscBool      set;

  PetscFunctionBeginUser;
  PetscCall(KeyReadReals(c, k, &n, &list, &set));
  if (set && n != want) CaseError(c, "%s: %" PetscInt_FMT " values; give %" PetscInt_FMT " (%s)", k->name, n, want, k->unit);
  else if (n == want)
    for (PetscInt e = 0; e < n; e++) member[e] = list[e];
  PetscCall(PetscFree(list));
  PetscFunctionReturn(0);
}

/* One row into its member of Case. */
static PetscErrorCode KeyRead(Case *c, const CaseKey *k)
{
  char     *member = (char *)c + k->offset;
  PetscInt  i;
  PetscBool set;

  PetscFunctionBeginUser;
  switch (k->type) {
  case KEY_REAL: PetscCall(KeyReadReal(c, k, (PetscReal *)member, NULL)); break;
  case KEY_INT: PetscCall(KeyReadInt(c, k, (PetscInt *)member, NULL)); break;
  case KEY_BOOL:
  case KEY_CHOICE:
    PetscCall(KeyReadChoice(c, k, &i, NULL));
    *(int *)member = (int)i;
    break;
  case KEY_STRING:
    PetscCall(OptionString(k->name, member, k->size, &set));
    if (!set || !member[0]) PetscCall(PetscStrncpy(member, k->given == KEY_OPTIONAL ? k->def_text : "", k->size));
    break;
  case KEY_REALS: PetscCall(ReadFixedReals(c, k, (PetscReal *)member)); break;
  }
  PetscFunctionReturn(0);
}

PetscErrorCode CaseReadKeys(Case *c)
{
  PetscFunctionBeginUser;
  for (PetscInt i = 0; i < CaseKeyCount; i++) {
    const CaseKey *k = &CaseKeys[i];
    if (!KeyInScene(c, k->scene)) continue; // given anyway: refused as unused (ReportLeftovers)
    if (k->read) PetscCall(k->read(c, k));
    else if (k->offset >= 0) PetscCall(KeyRead(c, k));
  }
  PetscFunctionReturn(0);
}
