#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>
#include "xdmf.h"

/* How a snapshot is appended with the file a whole XML document at every moment.

   The file ends in whole pages of 4096 bytes (spares), each a processing instruction of spaces:
   OPEN + spaces + TERM. XML allows processing instructions after the root element, holding any
   text but "?>", and no snapshot's text holds "?>" (the result file's name is escaped). After
   the last grid come FLIP (" !-- ", text in the collection), the closing tags CLOSE and an OPEN
   whose instruction ends at the TERM of its page. The next snapshot's text X, UNFLIP (" -->"
   and a line end), its grid G and a new FLIP + CLOSE + OPEN, is written after that OPEN and on
   into the spares that follow, never over an OPEN or a TERM: where a page is full, X breaks
   after a line of G, with "<!--" before the page's TERM and "-->" after the next page's OPEN.
     1. X is written, a page at a time: all of it inside processing instructions, so the
        document is the previous one, whatever part of X is written;
     2. the commit: the first byte of the old FLIP becomes "<", opening a comment that holds the
        old CLOSE, OPEN and whatever is left up to the UNFLIP of X. Now G is in the collection,
        the breaks are comments, the new CLOSE closes the collection and the new OPEN opens what
        is left of its page.
   The commit is one byte, written whole or not at all. A kill (-9 included) stops the process
   between writes, or within one: Linux copies a write into the page cache a page or folio at a
   time and checks for a fatal signal only between them (generic_perform_write,
   iomap_write_iter; folios are aligned to their size, at least 4096 bytes), so each write here,
   never across a page, is whole or absent, and every state between them is a whole document.
   A reader reads pages in order, each as it is at that moment (Linux does not lock a page it
   copies against writers, and a reader that reached the end may read on as the file grows).
   Any such mix is a whole document too: no OPEN or TERM is ever overwritten and nothing is
   written before a page's OPEN or after its TERM, so whatever the reader got of the text after
   the last commit it saw lies inside instructions, and that commit's comment closes at an
   UNFLIP written before it. Spares are appended one snapshot before they are written into: a
   reader that took the file's size before a spare existed and then read a later commit would
   have had to stall inside one read for a snapshot's interval.

   The cost of a snapshot is X, about |X| of spares and the commit: O(its size). The file keeps
   its last page and up to some pages of spares when the run ends. Nothing is synced to disk (as
   the result file's rows: they survive a killed process, not a crash of the machine). */

#define PAGE 4096

static const char HEAD[]   = "<?xml version=\"1.0\" ?>\n<Xdmf Version=\"3.0\">\n <Domain>\n  <Grid Name=\"%s\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
static const char FLIP[]   = " !-- "; // the commit turns its " " into "<"
static const char UNFLIP[] = " -->\n";
static const char CLOSE[]  = "  </Grid>\n </Domain>\n</Xdmf>\n";
static const char OPEN[]   = "<?lbdem-room "; // room for the next snapshots, to the end of its page
static const char TERM[]   = "?>\n";
static const char BREAK[]  = "<!--", RESUME[] = "-->"; // where X goes on in the next page

#define LEN(s) ((long long)sizeof(s) - 1)

static const char *DOUBLE = "NumberType=\"Float\" Precision=\"8\"", *INT = "NumberType=\"Int\" Precision=\"8\"";

/* A hyperslab of snapshot s of a growing dataset of shape (S, dims...): S = s + 1, the
   dataset's extent when the grid is written (it only grows). */
static void Slab(FILE *fp, const char *h5, const char *dataset, PetscInt s, int rank, const long long dims[], const char *type)
{
  fprintf(fp, "        <DataItem ItemType=\"HyperSlab\" Dimensions=\"");
  for (int k = 0; k < rank; k++) fprintf(fp, "%s%lld", k ? " " : "", dims[k]);
  fprintf(fp, "\" Type=\"HyperSlab\">\n          <DataItem Dimensions=\"3 %d\" Format=\"XML\">%" PetscInt_FMT, rank + 1, s);
  for (int k = 0; k < rank; k++) fprintf(fp, " 0");
  for (int k = 0; k <= rank; k++) fprintf(fp, " 1");
  fprintf(fp, " 1");
  for (int k = 0; k < rank; k++) fprintf(fp, " %lld", dims[k]);
  fprintf(fp, "</DataItem>\n          <DataItem Dimensions=\"%" PetscInt_FMT, s + 1);
  for (int k = 0; k < rank; k++) fprintf(fp, " %lld", dims[k]);
  fprintf(fp, "\" %s Format=\"HDF\">%s:%s</DataItem>\n        </DataItem>\n", type, h5, dataset);
}

static void FluidGrid(FILE *fp, const Xdmf *x, PetscInt s, PetscReal time)
{
  const XdmfLayout *l      = &x->layout;
  const long long   vec[4] = {l->nz, l->ny, l->nx, 3}, sca[3] = {l->nz, l->ny, l->nx};

  fprintf(fp, "     <Grid Name=\"fluid\" GridType=\"Uniform\">\n      <Time Value=\"%.17g\"/>\n", (double)time);
  fprintf(fp, "      <Topology TopologyType=\"3DCoRectMesh\" Dimensions=\"%" PetscInt_FMT " %" PetscInt_FMT " %" PetscInt_FMT "\"/>\n", l->nz, l->ny, l->nx);
  fprintf(fp, "      <Geometry GeometryType=\"ORIGIN_DXDYDZ\">\n        <DataItem Dimensions=\"3\" Format=\"XML\">%.17g %.17g %.17g</DataItem>\n", 0.5 * (double)l->dx, (double)l->y0, 0.5 * (double)l->dx); // z, y, x
  fprintf(fp, "        <DataItem Dimensions=\"3\" Format=\"XML\">%.17g %.17g %.17g</DataItem>\n      </Geometry>\n", (double)l->dx, (double)l->dx, (double)l->dx);
  fprintf(fp, "      <Attribute Name=\"velocity\" AttributeType=\"Vector\" Center=\"Node\">\n");
  Slab(fp, x->h5, "/snapshots/fields/velocity", s, 4, vec, DOUBLE);
  fprintf(fp, "      </Attribute>\n      <Attribute Name=\"density\" AttributeType=\"Scalar\" Center=\"Node\">\n");
  Slab(fp, x->h5, "/snapshots/fields/density", s, 3, sca, DOUBLE);
  fprintf(fp, "      </Attribute>\n     </Grid>\n");
}

static void ParticleGrid(FILE *fp, const Xdmf *x, PetscInt s, PetscReal time)
{
  const XdmfLayout *l      = &x->layout;
  const long long   vec[2] = {l->particles, 3};

  fprintf(fp, "     <Grid Name=\"particles\" GridType=\"Uniform\">\n      <Time Value=\"%.17g\"/>\n", (double)time);
  fprintf(fp, "      <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"%" PetscInt_FMT "\"/>\n      <Geometry GeometryType=\"XYZ\">\n", l->particles);
  Slab(fp, x->h5, "/snapshots/particles/position", s, 2, vec, DOUBLE);
  fprintf(fp, "      </Geometry>\n      <Attribute Name=\"velocity\" AttributeType=\"Vector\" Center=\"Node\">\n");
  Slab(fp, x->h5, "/snapshots/particles/velocity", s, 2, vec, DOUBLE);
  fprintf(fp, "      </Attribute>\n      <Attribute Name=\"angular_velocity\" AttributeType=\"Vector\" Center=\"Node\">\n");
  Slab(fp, x->h5, "/snapshots/particles/angular_velocity", s, 2, vec, DOUBLE);
  fprintf(fp, "      </Attribute>\n");
  for (int k = 0; k < 3; k++) {
    const char *name = k == 0 ? "radius" : k == 1 ? "species" : "id";
    fprintf(fp, "      <Attribute Name=\"%s\" AttributeType=\"Scalar\" Center=\"Node\">\n        <DataItem Dimensions=\"%" PetscInt_FMT "\" %s Format=\"HDF\">%s:/snapshots/particles/%s</DataItem>\n      </Attribute>\n", name, l->particles, k ? INT : DOUBLE, x->h5, name);
  }
  fprintf(fp, "     </Grid>\n");
}

/* Snapshot s as the temporal collection's child: a uniform grid, or with fields and particles
   a spatial collection of both. */
static void Snapshot(FILE *fp, const Xdmf *x, PetscInt s, PetscReal time)
{
  const PetscBool both = (PetscBool)(x->layout.nx && x->layout.particles);

  if (both) fprintf(fp, "   <Grid Name=\"snapshot\" GridType=\"Collection\" CollectionType=\"Spatial\">\n    <Time Value=\"%.17g\"/>\n", (double)time);
  if (x->layout.nx) FluidGrid(fp, x, s, time);
  if (x->layout.particles) ParticleGrid(fp, x, s, time);
  if (both) fprintf(fp, "   </Grid>\n");
}

static PetscErrorCode PWrite(const Xdmf *x, const char *buf, long long n, long long offset)
{
  PetscFunctionBeginUser;
  while (n > 0) {
    const ssize_t w = pwrite(x->fd, buf, (size_t)n, (off_t)offset);
    if (w < 0 && errno == EINTR) continue;
    PetscCheck(w > 0, PETSC_COMM_SELF, PETSC_ERR_FILE_WRITE, "cannot write %s: %s", x->path, w < 0 ? strerror(errno) : "no space");
    buf += w;
    n -= w;
    offset += w;
  }
  PetscFunctionReturn(0);
}

/* Append a spare page at the end of the file, in one write within the page. */
static PetscErrorCode Spare(Xdmf *x)
{
  char buf[PAGE];

  PetscFunctionBeginUser;
  memset(buf, ' ', sizeof(buf));
  memcpy(buf, OPEN, (size_t)LEN(OPEN));
  memcpy(buf + PAGE - LEN(TERM), TERM, (size_t)LEN(TERM));
  PetscCall(PWrite(x, buf, PAGE, x->eof));
  x->eof += PAGE;
  PetscFunctionReturn(0);
}

/* Lay X out from the room at x->reserve on (the top of the file): *pages is how many pages it
   touches, *last the first byte after it, *flip where its FLIP begins; with write, write it,
   a page at a time. X is UNFLIP (nh bytes), G (lines, ng bytes), FLIP + CLOSE + OPEN. */
static PetscErrorCode Lay(Xdmf *x, const char *text, long long nh, long long ng, long long n, PetscBool write, long long *pages, long long *last, long long *flip)
{
  char      buf[PAGE];
  long long pos = x->reserve, begin = pos, used = 0, at = 0;

  PetscFunctionBeginUser;
  *pages = 1;
  while (at < n) {
    const long long limit = pos - pos % PAGE + PAGE - LEN(TERM);
    long long       m;
    PetscBool       tail = PETSC_FALSE;
    if (at == 0) m = nh; // UNFLIP
    else if (at < nh + ng) m = (long long)((const char *)memchr(text + at, '\n', (size_t)(nh + ng - at)) - (text + at)) + 1; // a line of G
    else { // FLIP + CLOSE + OPEN, in one page
      m    = n - at;
      tail = PETSC_TRUE;
    }
    if (pos + m + (tail ? 0 : LEN(BREAK)) > limit) { // on to the next page
      if (at) {
        memcpy(buf + used, BREAK, (size_t)LEN(BREAK));
        used += LEN(BREAK);
      }
      if (write && used) PetscCall(PWrite(x, buf, used, begin));
      pos   = pos - pos % PAGE + PAGE + LEN(OPEN);
      begin = pos;
      used  = 0;
      (*pages)++;
      if (at) {
        memcpy(buf, RESUME, (size_t)LEN(RESUME));
        used = LEN(RESUME);
        pos += used;
      }
      PetscCheck(pos + m + LEN(BREAK) <= pos - pos % PAGE + PAGE - LEN(TERM), PETSC_COMM_SELF, PETSC_ERR_SUP, "a line of %lld bytes of XDMF does not fit in a page (result file name too long?)", m);
    }
    if (tail) *flip = pos;
    memcpy(buf + used, text + at, (size_t)m);
    used += m;
    pos += m;
    at += m;
  }
  if (write) PetscCall(PWrite(x, buf, used, begin));
  *last = pos;
  PetscFunctionReturn(0);
}

PetscErrorCode XdmfSetUp(Xdmf *x, const char *path, const char *h5, const XdmfLayout *l)
{
  size_t n = 0;

  PetscFunctionBeginUser;
  PetscCall(PetscMemzero(x, sizeof(*x)));
  x->layout = *l;
  x->fd     = -1;
  PetscCall(PetscStrncpy(x->path, path, sizeof(x->path)));
  for (const char *c = h5; *c; c++) { // text of the XML: &, < and > escaped (so no "?>" either)
    const char *e = *c == '&' ? "&amp;" : *c == '<' ? "&lt;" : *c == '>' ? "&gt;" : NULL;
    size_t      m = e ? strlen(e) : 1;
    PetscCheck(n + m < sizeof(x->h5), PETSC_COMM_SELF, PETSC_ERR_ARG_SIZ, "result file name too long: %s", h5);
    memcpy(x->h5 + n, e ? e : c, m);
    n += m;
  }
  PetscFunctionReturn(0);
}

/* The text of the next snapshot: X (the top of the file), or, for the first, the whole file: the
   head, G, FLIP, CLOSE, OPEN and spaces to the end of the page, TERM, then spares for two more.
   *nh and *ng are the bytes of UNFLIP (or the head) and G. */
static PetscErrorCode Text(const Xdmf *x, PetscReal time, char **text, long long *n, long long *nh, long long *ng)
{
  const char *name = x->layout.nx && x->layout.particles ? "snapshots" : x->layout.nx ? "fluid" : "particles";
  size_t      size = 0;
  FILE       *fp;

  PetscFunctionBeginUser;
  fp = open_memstream(text, &size);
  PetscCheck(fp, PETSC_COMM_SELF, PETSC_ERR_MEM, "cannot make the XDMF text of a snapshot");
  if (x->fd < 0) fprintf(fp, HEAD, name);
  else fprintf(fp, "%s", UNFLIP);
  PetscCheck(!fflush(fp), PETSC_COMM_SELF, PETSC_ERR_MEM, "cannot make the XDMF text of a snapshot");
  *nh = (long long)size;
  Snapshot(fp, x, x->count, time);
  PetscCheck(!fflush(fp), PETSC_COMM_SELF, PETSC_ERR_MEM, "cannot make the XDMF text of a snapshot");
  *ng = (long long)size - *nh;
  fprintf(fp, "%s%s%s", FLIP, CLOSE, OPEN);
  PetscCheck(!fflush(fp), PETSC_COMM_SELF, PETSC_ERR_MEM, "cannot make the XDMF text of a snapshot");
  if (x->fd < 0) {
    const long long whole = (long long)size + LEN(TERM), spares = 2 * ((*ng + 64) / (PAGE - 128) + 2);
    fprintf(fp, "%*s%s", (int)((PAGE - whole % PAGE) % PAGE), "", TERM);
    for (long long k = 0; k < spares; k++) fprintf(fp, "%s%*s%s", OPEN, (int)(PAGE - LEN(OPEN) - LEN(TERM)), "", TERM);
  }
  PetscCheck(!fclose(fp), PETSC_COMM_SELF, PETSC_ERR_MEM, "cannot make the XDMF text of a snapshot");
  *n = (long long)size;
  PetscFunctionReturn(0);
}

/* The first snapshot writes the whole file, to a temporary file renamed over any earlier one (a
   restart's, say), so the name always holds a whole document; the descriptor stays open. Each
   later one is appended in place, as the top of the file says. */
PetscErrorCode XdmfAppend(Xdmf *x, PetscReal time)
{
  char     *text = NULL;
  long long n, nh, ng, pages, last, flip;

  PetscFunctionBeginUser;
  PetscCall(Text(x, time, &text, &n, &nh, &ng));
  if (x->fd < 0) {
    char tmp[PETSC_MAX_PATH_LEN + 8];
    PetscCall(PetscSNPrintf(tmp, sizeof(tmp), "%s.tmp", x->path));
    x->fd = open(tmp, O_WRONLY | O_CREAT | O_TRUNC, 0666);
    PetscCheck(x->fd >= 0, PETSC_COMM_SELF, PETSC_ERR_FILE_OPEN, "cannot write %s: %s", tmp, strerror(errno));
    PetscCall(PWrite(x, text, n, 0));
    PetscCheck(!rename(tmp, x->path), PETSC_COMM_SELF, PETSC_ERR_FILE_WRITE, "cannot rename %s to %s: %s", tmp, x->path, strerror(errno));
    x->eof     = n;
    x->flip    = nh + ng;
    x->reserve = x->flip + LEN(FLIP) + LEN(CLOSE) + LEN(OPEN);
    pages      = (ng + 64) / (PAGE - 128) + 1;
  } else {
    PetscCall(Lay(x, text, nh, ng, n, PETSC_FALSE, &pages, &last, &flip));
    while (x->eof < last) PetscCall(Spare(x)); // more than the spares (not in the course of a run)
    PetscCall(Lay(x, text, nh, ng, n, PETSC_TRUE, &pages, &last, &flip)); // 1. inside instructions
    PetscCall(PWrite(x, "<", 1, x->flip));                                  // 2. the commit
    x->flip    = flip;
    x->reserve = last;
  }
  free(text);
  while (x->eof - (x->reserve - x->reserve % PAGE + PAGE) < (pages + 1) * PAGE) PetscCall(Spare(x)); // for the next snapshot
  x->count++;
  PetscFunctionReturn(0);
}

PetscErrorCode XdmfClose(Xdmf *x)
{
  PetscFunctionBeginUser;
  if (x->fd < 0) PetscFunctionReturn(0);
  PetscCheck(!close(x->fd), PETSC_COMM_SELF, PETSC_ERR_FILE_WRITE, "cannot write %s: %s", x->path, strerror(errno));
  x->fd = -1;
  PetscFunctionReturn(0);
}
