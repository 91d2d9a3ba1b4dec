# nbgrader's configuration of a course that hands out this book's labs (see book/teaching.md).
# `make labs` copies it into the course directory it writes; copy it into your own course
# directory, or merge these lines into your nbgrader_config.py.
c = get_config()  # noqa: F821 (nbgrader provides get_config)

# One course directory on one machine. A course with a shared database sets an SQLAlchemy URL:
# c.CourseDirectory.db_url = "postgresql://grader@db.example.org/dqn_course"
c.CourseDirectory.course_id = "deep-q-swing"

# Autograding runs every cell of a submission; a cell that runs longer than this (in seconds)
# is interrupted and its test gets no points, so an endless loop cannot stall the grading.
# The labs' slowest cells (the seed study of Lab 5, the swing checks of Lab 6) need about a
# minute on a laptop.
c.Execute.timeout = 300
