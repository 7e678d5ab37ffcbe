:- module(kb_bounded,
          [ bounded_length/2,       % ?List, ?N
            bounded_numlist/3,      % +Low, +High, -List
            bounded_functor/3,      % ?Term, ?Name, ?Arity
            bounded_univ/2,         % ?Term, ?List
            bounded_msort/2,        % +List, -Sorted
            bounded_sort/2,         % +List, -Sorted
            bounded_sort/4,         % +Key, +Order, +List, -Sorted
            bounded_list_to_set/2,  % +List, -Set
            bounded_text/2,         % +Pred, +Args
            text_char_code/2,       % ?Char, ?Code
            stepwise_memberchk/2,   % ?X, +List
            stepwise_subtract/3,    % +List, +Delete, -Rest
            text_size/2,            % +Term, -Size
            depth_within/2,         % +Term, +Max
            forget_text_made/0
          ]).
:- use_module(library(error), [must_be/2]).
:- use_module(library(lists), [list_to_set/2, numlist/3, member/2]).
:- use_module(library(apply), [foldl/4]).
:- use_module(library(yall), [(>>)/5]).
:- use_module(settings, [kb_setting/2]).

:- multifile sandbox:safe_primitive/1.

/** <module> The rule words that would build in one step, bounded

Every word of the rule vocabulary (kb_vocabulary) does a bounded amount
of work in one step, so that a goal always reaches the next inference,
where the time and inference limits of kb_sandbox are checked. The
predicates that would build a list, an atom or a sorted list of any
length in one C call (length/2, numlist/3, msort/2, atom_concat/3, ...)
are replaced by the versions here, which refuse inputs longer than
max_list_length, max_text_length or max_sort_size, and a call that makes
more text than max_text_per_call: error(resource_error(Setting),
bounded(Limit)). No text they make holds a code no text outside Prolog
can hold, and no term they make is '$v'/N, the monitor's own (kb_watch).

The vocabulary's table names them as its own (kb_vocabulary:bounded_length/2,
...): kb_vocabulary imports them, and a stored rule calls them so.

    ?- catch(bounded_length(_, 200000), E, true).
    E = error(resource_error(max_list_length), bounded(100000)).

text_size/2 and depth_within/2 measure terms the same way, for the facts
rules conclude (kb_models, kb_sensing).
*/

%   last_code(-Code): the last code of Unicode (U+10FFFF); an integer past
%   it is no character's code.
last_code(0x10FFFF).

%   utf16_halves(-First, -Last): the codes that stand for half of a UTF-16
%   pair (U+D800 to U+DFFF), which no text outside Prolog can hold alone.
utf16_halves(0xD800, 0xDFFF).

% (Both are put in where they are used as the clauses are compiled: they
% are tested for every code of every text a rule makes of codes.)
goal_expansion(last_code(C), C = V) :- last_code(V).
goal_expansion(utf16_halves(F, L), (F = VF, L = VL)) :- utf16_halves(VF, VL).

%!  forget_text_made is det.
%
%   A call starts: it has made no text yet (max_text_per_call).
forget_text_made :-
    nb_setval(reprise_text_made, 0).

max_list_length(N) :- kb_setting(max_list_length, N).
max_text_length(N) :- kb_setting(max_text_length, N).

% Setting is max_list_length or max_text_length; Limit its value.
too_long(Setting, Limit) :-
    throw(error(resource_error(Setting), bounded(Limit))).

check_count(N, Setting) :-
    (   integer(N), kb_setting(Setting, Max), N > Max
    ->  too_long(Setting, Max)
    ;   true
    ).

% The length of a list, or of its proper part; fails for a partial list.
list_length(L, N) :-
    '$skip_list'(N, L, Tail),
    Tail == [].

check_list(L) :-
    (   '$skip_list'(N, L, _), max_list_length(Max), N > Max
    ->  too_long(max_list_length, Max)
    ;   true
    ).

bounded_length(L, N) :-
    check_count(N, max_list_length),
    length(L, N).

bounded_numlist(L, H, R) :-
    must_be(integer, L),
    must_be(integer, H),
    Count is H - L + 1,
    check_count(Count, max_list_length),
    numlist(L, H, R).

bounded_functor(T, N, A) :-
    check_count(A, max_list_length),
    not_a_sensor_number(N),
    functor(T, N, A).

bounded_univ(T, L) :-
    (   nonvar(L) -> check_list(L), ( L = [N|_] -> not_a_sensor_number(N) ; true ) ; true ),
    T =.. L.

% '$v'/N stands for a sensor's number inside the monitor (kb/watch.pl): no rule
% writes it (kb_rule_checks), and none makes it.
not_a_sensor_number(N) :-
    (   N == '$v'
    ->  throw(error(domain_error(rule_without_reserved_terms, N), reserved(made)))
    ;   true
    ).

% Sorting compares elements in C: the list's length bounds the number of
% comparisons, the size of its elements (shared parts counted each time
% they occur) what each costs.
bounded_msort(L, S) :- check_sort(L), msort(L, S).
bounded_sort(L, S) :- check_sort(L), sort(L, S).
bounded_sort(K, O, L, S) :- check_sort(L), sort(K, O, L, S).
bounded_list_to_set(L, S) :- check_sort(L), list_to_set(L, S).

check_sort(L) :-
    check_list(L),
    kb_setting(max_sort_size, Max),
    (   flat_size(L, 0, Size) -> Size =< Max   % numbers, names and pairs of them
    ;   term_size_within(L, Max)
    ->  true
    ;   too_long(max_sort_size, Max)
    ).

% The size of a list of numbers, atoms and Key-Value pairs of them, as
% term_size_within/2 counts it (3 for each cell and each pair, 1 and its
% length for each atom): what most sorts sort (distances to places).
flat_size([], S0, S) :- S is S0 + 1.
flat_size([E|Es], S0, S) :-
    (   E = K-V -> atomic_size(K, SK), atomic_size(V, SV), S1 is S0 + 8 + SK + SV
    ;   atomic_size(E, SE), S1 is S0 + 4 + SE
    ),
    flat_size(Es, S1, S).

atomic_size(X, 0) :- float(X), !.
atomic_size(X, N) :- integer(X), !, N is msb(abs(X) + 1) // 3.
atomic_size(X, N) :- atom(X), atom_length(X, N).

% Term has at most Max nodes and characters of text, shared parts counted
% as often as they occur (so a term with shared parts is as large as the
% tree it stands for): what comparing it costs at most.
term_size_within(Term, Max) :-
    size_left(Term, Max, Left),
    Left >= 0.

size_left(_, Left, Left) :- Left < 0, !.
size_left(T, Left0, Left) :- var(T), !, Left is Left0 - 1.
size_left(T, Left0, Left) :- float(T), !, Left is Left0 - 1.      % one word, however printed
size_left(T, Left0, Left) :- integer(T), !, Left is Left0 - 1 - msb(abs(T) + 1) // 3.  % >= digits
size_left(T, Left0, Left) :- atomic(T), !, atom_length(T, N), Left is Left0 - 1 - N.
size_left(T, Left0, Left) :-
    compound_name_arity(T, _, A),
    Left1 is Left0 - 1 - A,
    size_args(1, A, T, Left1, Left).

size_args(I, A, _, Left, Left) :- ( I > A ; Left < 0 ), !.
size_args(I, A, T, Left0, Left) :-
    arg(I, T, X),
    size_left(X, Left0, Left1),
    I1 is I + 1,
    size_args(I1, A, T, Left1, Left).

%!  depth_within(+Term, +Max) is semidet.
%
%   Term is nested at most Max deep (the elements of a list one deeper than
%   the list, however long it is). A term deeper than that is refused where
%   a rule makes a fact of it: SWI-Prolog's C code (assert, printing) goes
%   into such a term recursively, and a C stack has no limit to catch.
depth_within(T, _) :- \+ compound(T), !.
depth_within(_, 0) :- !, fail.
depth_within(T, D) :-
    D1 is D - 1,
    (   T = [_|_]
    ->  elements_within(T, D1)
    ;   compound_name_arity(T, _, A),
        args_within(1, A, T, D1)
    ).

elements_within(L, D) :-
    (   L = [H|T] -> depth_within(H, D), elements_within(T, D)
    ;   depth_within(L, D)
    ).

args_within(I, A, T, D) :-
    (   I > A
    ->  true
    ;   arg(I, T, X), depth_within(X, D),
        I1 is I + 1, args_within(I1, A, T, D)
    ).

%!  text_size(+Term, -Size) is det.
%
%   About how much text Term is: a node counts one, a text its length
%   (shared parts counted as often as they occur). Counting stops past
%   max_model_size: a Size above it only says so.
text_size(Term, Size) :-
    kb_setting(max_model_size, Max),
    Cap is Max + 1,
    size_left(Term, Cap, Left),
    Size is Cap - max(Left, 0).

% memberchk/2 and subtract/3 go through the list one inference per element
% (in C, a list of long texts would be one step of any length).
stepwise_memberchk(X, L) :-
    once(lists:member(X, L)).

stepwise_subtract([], _, []).
stepwise_subtract([E|T], D, R) :-
    (   once(lists:member(E, D)) -> R = R1 ; R = [E|R1] ),
    stepwise_subtract(T, D, R1).

% The characters of a text argument: an atom, string or number, or a
% list of characters, codes or texts (as atomic_list_concat/2 takes them),
% each element at least one. A list longer than max_text_length is that
% long at least, and is not gone through.
text_length(T, N) :-
    (   atomic(T) -> atom_length(T, N)
    ;   list_length(T, Len)
    ->  (   max_text_length(Max), Len > Max
        ->  N = Len
        ;   foldl(element_length, T, 0, N)
        )
    ;   N = 0
    ).

% A code counts as one character (a code is at most 7 digits as text).
element_length(E, N0, N) :-
    (   integer(E), E >= 0, last_code(Last), E =< Last -> N is N0 + 1
    ;   atomic(E) -> atom_length(E, L), N is N0 + max(1, L)
    ;   N is N0 + 1
    ).

% All the text a call of Pred on Args touches: the texts of its arguments,
% and a separator as often as it joins (atomic_list_concat/3).
texts_length(atomic_list_concat, [L, Sep, A], N) :- !,
    texts_length(any, [L, A], N0),
    text_length(Sep, NS),
    (   list_length(L, Len) -> Joins is max(0, Len - 1) ; Joins = 0 ),
    N is N0 + NS * max(1, Joins).
texts_length(_, Args, N) :-
    foldl([A, N0, N1]>>(text_length(A, L), N1 is N0 + L), Args, 0, N).

%   bounded_text(+Pred, +Args) calls Pred(Args...), a predicate on texts,
%   when all its texts together are at most max_text_length characters
%   (so that one step, a search in a text say, is short), and counts the
%   text each solution makes against max_text_per_call (atoms live outside
%   the stacks max_stack_bytes_per_call limits, and an enumeration such as
%   sub_atom/5 makes many).
bounded_text(Pred, Args) :-
    texts_length(Pred, Args, Total),
    max_text_length(Max),
    (   Total > Max -> too_long(max_text_length, Max) ; true ),
    codes_representable(Pred, Args),
    Goal =.. [Pred|Args],
    call(Goal),
    texts_length(Pred, Args, Made),
    text_made(Made).

% Text is made of codes only here (and by char_code/2): none may be one that
% no text outside Prolog can hold, NUL or half of a UTF-16 pair (U+D800 to
% U+DFFF), which JSON, the database and every reader would refuse or mangle.
codes_representable(Pred, [_, Codes]) :-
    memberchk(Pred, [atom_codes, string_codes]),
    is_list(Codes), !,
    forall(member(C, Codes), representable_code(C)).
codes_representable(_, _).

text_char_code(C, N) :-
    (   var(C), integer(N) -> representable_code(N) ; true ),
    char_code(C, N).

representable_code(C) :-
    (   integer(C), utf16_halves(First, Last), ( C =:= 0 ; C >= First, C =< Last )
    ->  throw(error(domain_error(representable_code, C), text_made))
    ;   true
    ).

text_made(N) :-
    (   nb_current(reprise_text_made, N0) -> true ; N0 = 0 ),
    N1 is N0 + N,
    nb_setval(reprise_text_made, N1),
    kb_setting(max_text_per_call, Max),
    (   N1 > Max -> too_long(max_text_per_call, Max) ; true ).

% The bounded versions are as safe as what they bound (library(sandbox) is
% the second wall: see kb_sandbox). Last: library(sandbox) takes a
% declaration only of a predicate already defined.
sandbox:safe_primitive(kb_bounded:bounded_length(_, _)).
sandbox:safe_primitive(kb_bounded:bounded_numlist(_, _, _)).
sandbox:safe_primitive(kb_bounded:bounded_functor(_, _, _)).
sandbox:safe_primitive(kb_bounded:bounded_univ(_, _)).
sandbox:safe_primitive(kb_bounded:bounded_msort(_, _)).
sandbox:safe_primitive(kb_bounded:bounded_sort(_, _)).
sandbox:safe_primitive(kb_bounded:bounded_sort(_, _, _, _)).
sandbox:safe_primitive(kb_bounded:bounded_list_to_set(_, _)).
sandbox:safe_primitive(kb_bounded:bounded_text(_, _)).
sandbox:safe_primitive(kb_bounded:text_char_code(_, _)).
sandbox:safe_primitive(kb_bounded:stepwise_memberchk(_, _)).
sandbox:safe_primitive(kb_bounded:stepwise_subtract(_, _, _)).
