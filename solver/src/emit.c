#include <math.h>
#include "emit.h"

/* The length of the UTF-8 sequence at s (1 to 4) and its code point, or 0 where it is not one:
   overlong forms, surrogates and code points above U+10FFFF included. */
static int UTF8Length(const unsigned char *s, unsigned int *code)
{
  const unsigned char c = s[0];
  int                 n;
  unsigned int        cp;

  *code = c;
  if (c < 0x80) return 1;
  if (c >= 0xC2 && c <= 0xDF) n = 2, cp = c & 0x1F;
  else if (c >= 0xE0 && c <= 0xEF) n = 3, cp = c & 0x0F;
  else if (c >= 0xF0 && c <= 0xF4) n = 4, cp = c & 0x07;
  else return 0;
  for (int k = 1; k < n; k++) {
    if ((s[k] & 0xC0) != 0x80) return 0;
    cp = (cp << 6) | (s[k] & 0x3F);
  }
  if ((n == 3 && cp < 0x800) || (n == 4 && (cp < 0x10000 || cp > 0x10FFFF)) || (cp >= 0xD800 && cp <= 0xDFFF)) return 0;
  *code = cp;
  return n;
}

/* The body of a quoted string, in JSON or in YAML's double-quoted style: both take \" \\ \n \t
   and \uXXXX. The C1 controls and the line and paragraph separators are escaped too: YAML and
   many line readers (Python's str.splitlines) take U+0085, U+2028 and U+2029 for line breaks,
   which would cut an event in two. YAML also escapes DEL. */
static void QuotedBody(FILE *fp, const char *str, PetscBool yaml)
{
  const unsigned char *s = (const unsigned char *)str;

  while (*s) {
    unsigned int cp;
    const int    n = UTF8Length(s, &cp);
    if (!n) {
      fputs("\\ufffd", fp);
      s++;
      continue;
    }
    if ((cp >= 0x80 && cp <= 0x9F) || cp == 0x2028 || cp == 0x2029) {
      fprintf(fp, "\\u%04x", cp);
      s += n;
      continue;
    }
    if (n > 1) {
      fwrite(s, 1, (size_t)n, fp);
      s += n;
      continue;
    }
    if (*s == '"' || *s == '\\') fprintf(fp, "\\%c", *s);
    else if (*s == '\n') fputs("\\n", fp);
    else if (*s == '\t') fputs("\\t", fp);
    else if (*s < 0x20 || (yaml && *s == 0x7F)) fprintf(fp, "\\u%04x", *s);
    else fputc(*s, fp);
    s++;
  }
}

void EmitJSONString(FILE *fp, const char *s)
{
  fputc('"', fp);
  QuotedBody(fp, s, PETSC_FALSE);
  fputc('"', fp);
}

void EmitYAMLString(FILE *fp, const char *s)
{
  fputc('"', fp);
  QuotedBody(fp, s, PETSC_TRUE);
  fputc('"', fp);
}

void EmitJSONKeyString(FILE *fp, const char *key, const char *s)
{
  fprintf(fp, ", \"%s\": ", key);
  EmitJSONString(fp, s);
}

void EmitJSONRealValue(FILE *fp, double v)
{
  if (isfinite(v)) fprintf(fp, "%.17g", v);
  else fputs("null", fp);
}

void EmitJSONReal(FILE *fp, const char *key, double v)
{
  fprintf(fp, ", \"%s\": ", key);
  EmitJSONRealValue(fp, v);
}

void EmitJSONInt(FILE *fp, const char *key, PetscInt64 v) { fprintf(fp, ", \"%s\": %" PetscInt64_FMT, key, v); }

void EmitJSONRealList(FILE *fp, const PetscReal *v, PetscInt n)
{
  fputc('[', fp);
  for (PetscInt j = 0; j < n; j++) {
    if (j) fputs(", ", fp);
    EmitJSONRealValue(fp, v[j]);
  }
  fputc(']', fp);
}

void EmitJSONReals(FILE *fp, const char *key, const PetscReal *v, PetscInt n)
{
  fprintf(fp, ", \"%s\": ", key);
  EmitJSONRealList(fp, v, n);
}

void EmitJSONInts(FILE *fp, const char *key, const PetscInt *v, PetscInt n)
{
  fprintf(fp, ", \"%s\": [", key);
  for (PetscInt j = 0; j < n; j++) fprintf(fp, "%s%" PetscInt_FMT, j ? ", " : "", v[j]);
  fputc(']', fp);
}

/* The end of component i of a dotted key (0: the first): the offset of the dot after it, or its length. */
static size_t ComponentEnd(const char *key, int i)
{
  const char *s = key;

  for (int k = 0;; k++) {
    const char *dot = strchr(s, '.');
    if (!dot) return strlen(key);
    if (k == i) return (size_t)(dot - key);
    s = dot + 1;
  }
}

static int Parents(const char *key)
{
  int n = 0;

  for (; *key; key++) n += *key == '.';
  return n;
}

void EmitYAMLKey(FILE *fp, const char *previous, const char *key)
{
  const int   parents = Parents(key), before = previous ? Parents(previous) : 0;
  int         shared  = 0; // parents the two keys share
  const char *s       = key;

  while (shared < parents && shared < before) {
    const size_t a = ComponentEnd(key, shared), b = ComponentEnd(previous, shared);
    if (a != b || strncmp(key, previous, a)) break;
    shared++;
  }
  for (int level = 0; level <= parents; level++) {
    const char  *dot = strchr(s, '.');
    const size_t n   = dot ? (size_t)(dot - s) : strlen(s);
    if (level >= shared) fprintf(fp, "%*s%.*s:%s", 2 * level, "", (int)n, s, level < parents ? "\n" : " ");
    s = dot ? dot + 1 : s + n;
  }
}
