:- module(kb_rule_store,
          [ rule_record/5,          % ?Id, ?Kind, ?Name, ?Origin, ?Time
            rule_clause/2,          % ?Id, ?ClauseRef
            rule_key/3,             % ?Key, ?Origin, ?Id
            rule_text/2,            % ?Id, ?Text
            rule_public_id/2        % +Id, -PublicId
          ]).

:- dynamic rule_record/5,            % Id, Kind, Name, Origin, Time
           rule_clause/2,            % Id, ClauseRef
           rule_key/3,               % Key, Origin, Id: what a text defines
           rule_text/2.              % Id, Text: the clause as written

/** <module> The records of the clauses the knowledge base holds

One record for each clause that came in through kb_rulebase (the default
rules and the rules users add alike): its id, kind, name, origin and the
time it was added (rule_record/5), the clause in kb_rules it stands for
(rule_clause/2), its text as written (rule_text/2), and what a text
defines that only it may define (rule_key/3). They change only inside
the transaction that adds or removes a text: kb_rulebase keeps the
records, kb_rule_checks notes what each text defines; the recovery index
(kb_recovery_index), the meter (kb_rule_meter) and the messages
(kb_messages) read them.

    ?- rule_record(_, recovery_rule, regrasp_next, Origin, _).
    Origin = builtin.
*/

%!  rule_record(?Id, ?Kind, ?Name, ?Origin, ?Time) is nondet.
%
%   Clause Id, of Kind (kb_rule_checks:rule_kind/2), named Name (its kind
%   and what it is about, or a rule's own name), came from Origin
%   (`builtin`, or the text a user added) at Time.

%!  rule_public_id(+Id, -PublicId) is det.
%
%   The id users know a clause by: the id of the text it came with (for
%   rules added over HTTP), or its own id for built-in clauses.
rule_public_id(Id, Public) :-
    (   rule_record(Id, _, _, Origin, _), Origin \== builtin
    ->  Public = Origin
    ;   Public = Id
    ).
